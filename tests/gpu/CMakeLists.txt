cloudgi_test(device_memory_gpu_test LABELS gpu SOURCES device_memory_gpu_test.cc
             LIBS cloudgi_gpu)
