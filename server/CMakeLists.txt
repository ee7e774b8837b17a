# cloudgi-server: the daemon. Lives in <build>/server/ so it finds
# <build>/server/worker/cloudgi-worker through <exe dir>/../server/worker/.
add_executable(cloudgi-server main.cc)
target_link_libraries(cloudgi-server PRIVATE cloudgi_service cloudgi_warnings)
