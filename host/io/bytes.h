// Sizes in bytes as people write them: for messages, and for options such as --memory-cap.
#pragma once

#include <cstdint>
#include <string>

namespace cs::io {

// "512 B", "3.2 KiB", "256.0 MiB", "2.61 GiB".
std::string format_bytes(std::uint64_t bytes);
// "268435456", "256M", "256MiB", "256MB", "1.5G", "64k": a number with an optional unit K, M, G or T
// (binary: 1024, 1024^2, ...; "B", "iB" and any case accepted after it). Throws std::invalid_argument
// naming `option` for anything else, 0, or a size beyond 2^63.
std::uint64_t parse_bytes(const std::string& option, const std::string& text);

}  // namespace cs::io
