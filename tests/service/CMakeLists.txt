# Tests: see tests/CMakeLists.txt for cloudgi_test().
cloudgi_test(store_test LABELS unit SOURCES store_test.cc LIBS cloudgi_store)
cloudgi_test(convert_test LABELS unit SOURCES convert_test.cc protocol_test.cc
             LIBS cloudgi_convert cloudgi_worker_protocol)
cloudgi_test(service_test LABELS integration SOURCES service_test.cc LIBS cloudgi_service)
target_compile_definitions(service_test PRIVATE
  CLOUDGI_WORKER_PATH="$<TARGET_FILE:cloudgi-worker>"
  CLOUDGI_SERVER_PATH="$<TARGET_FILE:cloudgi-server>")
add_dependencies(service_test cloudgi-worker cloudgi-server)
cloudgi_test(bake_service_test LABELS integration SOURCES bake_service_test.cc
             LIBS cloudgi_service)
target_compile_definitions(bake_service_test PRIVATE
  CLOUDGI_WORKER_PATH="$<TARGET_FILE:cloudgi-worker>")
add_dependencies(bake_service_test cloudgi-worker)
cloudgi_test(derived_cache_test LABELS unit SOURCES derived_cache_test.cc
             LIBS cloudgi_derived_cache)
cloudgi_test(worker_memo_test LABELS unit SOURCES worker_memo_test.cc
             LIBS cloudgi_worker_lib cloudgi_service)
