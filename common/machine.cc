#include "common/machine.h"

#include <unistd.h>

#include <algorithm>

namespace cloudgi {

int64_t PhysicalMemoryBytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGE_SIZE);
  return pages > 0 && page > 0 ? static_cast<int64_t>(pages) * page : 0;
}

int64_t DefaultMemoryBudget(int64_t address_space_limit, int concurrent) {
  const int64_t physical = PhysicalMemoryBytes();
  int64_t budget = physical > 0 ? physical / 4 * 3 : int64_t{8} << 30;
  budget /= std::max(1, concurrent);
  if (address_space_limit > 0) budget = std::min(budget, address_space_limit / 2);
  return budget;
}

}  // namespace cloudgi
