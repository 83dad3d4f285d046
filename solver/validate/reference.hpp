#pragma once
// Published reference data (data/reference/*.csv) read at run time.
#include <string>
#include <vector>

namespace caisson {

struct ReferenceTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::vector<double> column(const std::string& name) const;
};

// The directory: $CAISSON_REFERENCE_DIR, else the source tree's data/reference (compiled in).
std::string reference_dir();
// Reads NAME (relative to reference_dir()); throws InputError naming the file when it is missing or malformed.
ReferenceTable read_reference_csv(const std::string& name);

}  // namespace caisson
