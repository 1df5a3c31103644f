// Invariant checks that print both sides. BAKER_CHECK* stay on in release builds and are for
// cheap checks outside hot loops; BAKER_DCHECK* compile away unless NDEBUG is unset.
#pragma once
#include <sstream>

#include "common/error.h"

#define BAKER_CHECK_OP(a, op, b)                                                               \
  do {                                                                                         \
    const auto& baker_a_ = (a);                                                                \
    const auto& baker_b_ = (b);                                                                \
    if (!(baker_a_ op baker_b_)) {                                                             \
      std::ostringstream baker_os_;                                                            \
      baker_os_ << __FILE__ << ":" << __LINE__ << ": check failed: " #a " " #op " " #b << " (" \
                << baker_a_ << " vs " << baker_b_ << ")";                                      \
      throw ::baker::InvariantError(baker_os_.str());                                          \
    }                                                                                          \
  } while (0)

#define BAKER_CHECK(cond)                                                   \
  do {                                                                      \
    if (!(cond)) {                                                          \
      std::ostringstream baker_os_;                                         \
      baker_os_ << __FILE__ << ":" << __LINE__ << ": check failed: " #cond; \
      throw ::baker::InvariantError(baker_os_.str());                       \
    }                                                                       \
  } while (0)
#define BAKER_CHECK_EQ(a, b) BAKER_CHECK_OP(a, ==, b)
#define BAKER_CHECK_LT(a, b) BAKER_CHECK_OP(a, <, b)
#define BAKER_CHECK_LE(a, b) BAKER_CHECK_OP(a, <=, b)

#ifdef NDEBUG
#define BAKER_DCHECK(cond) ((void)0)
#else
#define BAKER_DCHECK(cond) BAKER_CHECK(cond)
#endif
