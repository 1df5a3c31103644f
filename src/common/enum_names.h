// Enums spelled by a table of names in declaration order: one spelling for options, reports and
// errors, and one parser for all of them.
#pragma once
#include <cstddef>
#include <string>

#include "common/error.h"

namespace baker {

template <class E, size_t N>
const char* enumName(E e, const char* const (&names)[N]) {
  const size_t i = static_cast<size_t>(e);
  return i < N ? names[i] : "?";
}

// Throws SettingError(setting) listing the names when `s` is none of them.
template <class E, size_t N>
E parseEnum(const std::string& s, const char* const (&names)[N], const char* setting) {
  std::string all;
  for (size_t i = 0; i < N; ++i) {
    if (s == names[i]) return static_cast<E>(i);
    all += std::string(i == 0 ? "" : i + 1 == N ? " or " : ", ") + names[i];
  }
  throw SettingError(setting, "'" + s + "' is not known (use " + all + ")");
}

}  // namespace baker
