// A user's program: takes remarl in through CMake and uses a few of its parts.
#include <remarl/remarl.hpp>

#include <cstdio>

int main() {
  remarl::Rng rng = remarl::Rng::stream(42, 7);
  remarl::Vector x = remarl::Vector::Zero(4);
  for (remarl::Index i = 0; i < x.size(); ++i) x[i] = static_cast<float>(rng.uniform());
  try {
    remarl::check_shape(x, 3, 1, "consumer", "x");
    return 1;  // must have thrown
  } catch (const remarl::Error& e) {
    // The ABI namespace follows the consumer's own flags (no -march from remarl's target).
    std::printf("remarl %s (%s) consumer ok: %s\n", remarl::kVersion, remarl::kAbiNamespace, e.what());
  }
  return 0;
}
