# Content-addressed blob store on disk and SQLite metadata (scenes, revisions, jobs, actions).
add_library(cloudgi_store STATIC cas.cc meta_db.cc store.cc)
target_link_libraries(cloudgi_store
  PUBLIC cloudgi_common absl::status absl::statusor absl::strings
  PRIVATE cloudgi_warnings SQLite::SQLite3)

# The bounded cache of derived data (shadow maps) that bakes share across revisions.
add_library(cloudgi_derived_cache STATIC derived_cache.cc)
target_include_directories(cloudgi_derived_cache PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_derived_cache
  PUBLIC cloudgi_common absl::status absl::statusor absl::strings
  PRIVATE cloudgi_warnings)
