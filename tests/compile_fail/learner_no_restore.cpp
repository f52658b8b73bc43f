// expect: remarl::Learner: restore must be callable as `void restore\(const State& s\)`
// A learner without restore(), handed to Recursion: the first error names the missing member.
#include "remarl/recursion/recursion.hpp"

struct NoRestore {
  struct State {
    double x = 0;
  };
  using Policies = double;
  State state() const { return {}; }
  Policies policies() const { return 0.0; }
  void update(const Policies&, int) {}
};

int main() {
  remarl::Recursion<2, NoRestore> re;
  return 0;
}
