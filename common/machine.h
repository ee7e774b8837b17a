// Facts about the machine a bake runs on (CPU side).
#ifndef CLOUDGI_COMMON_MACHINE_H_
#define CLOUDGI_COMMON_MACHINE_H_

#include <cstdint>

namespace cloudgi {

// Physical memory in bytes (sysconf); 0 when unknown.
int64_t PhysicalMemoryBytes();

// The memory budget of one bake when its settings give none (issue 5): 3/4 of the machine's
// physical memory shared by `concurrent` bakes, and at most half of `address_space_limit`
// (the bake process's RLIMIT_AS, bytes; 0 = none): Vulkan drivers reserve address space well
// beyond what they touch. 8 GiB when the machine's memory is unknown.
int64_t DefaultMemoryBudget(int64_t address_space_limit, int concurrent = 1);

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_MACHINE_H_
