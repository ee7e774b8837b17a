# Content-addressed blob store on disk and SQLite metadata (scenes, revisions, jobs, actions).
add_library(cloudgi_store STATIC cas.cc meta_db.cc store.cc)
target_link_libraries(cloudgi_store
  PUBLIC cloudgi_common absl::status absl::statusor absl::strings
  PRIVATE cloudgi_warnings SQLite::SQLite3)
