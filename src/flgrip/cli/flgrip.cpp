// The flgrip executable: a thin wrapper over cli::run_main.
#include <string>
#include <vector>

#include "flgrip/cli/commands.hpp"

int main(int argc, char** argv) {
  return flgrip::cli::run_main(std::vector<std::string>(argv + 1, argv + argc));
}
