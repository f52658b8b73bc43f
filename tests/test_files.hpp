// tests/test_files.hpp — small file helpers shared by the tests that read what a run wrote.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_TEST_FILES_HPP
#define REMARL_TESTS_TEST_FILES_HPP

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace remarl_test {

/// The whole content of file `p` ("" when it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace remarl_test

#endif  // REMARL_TESTS_TEST_FILES_HPP
