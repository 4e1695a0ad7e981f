#include "common/shortest_decimal.h"

#include <array>
#include <charconv>

namespace hivt {

std::string ShortestDecimal(double value) {
  std::array<char, 32> buffer{};
  const std::to_chars_result result =
      std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  return std::string(buffer.data(), result.ptr);
}

}  // namespace hivt
