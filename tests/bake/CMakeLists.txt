# Tests: see tests/CMakeLists.txt for cloudgi_test().
cloudgi_test(bake_unit_test LABELS unit SOURCES bake_unit_test.cc
             LIBS cloudgi_bake cloudgi_gpu)
cloudgi_test(bake_gpu_test LABELS gpu SOURCES bake_gpu_test.cc
             LIBS cloudgi_bake cloudgi_gpu)
cloudgi_test(gbuffer_test LABELS gpu SOURCES gbuffer_test.cc
             LIBS cloudgi_bake cloudgi_gpu)
