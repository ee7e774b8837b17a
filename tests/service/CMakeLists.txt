# Tests: see tests/CMakeLists.txt for cloudgi_test().
