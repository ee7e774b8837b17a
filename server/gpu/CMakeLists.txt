# The Vulkan RAII layer (design §7): the only home of vkCreate*/vkDestroy*.
add_library(cloudgi_gpu STATIC
  commands.cc
  context.cc
  pipeline.cc
  resources.cc
  vk_status.cc
)
target_include_directories(cloudgi_gpu PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(cloudgi_gpu
  PUBLIC Vulkan::Vulkan absl::status absl::statusor absl::strings
  PRIVATE cloudgi_warnings)
