// Reading the TOML files of libdem (simulate configs, imaging models): errors as ConfigError naming the
// file (and the line, for a syntax error).
#pragma once

#include <toml++/toml.h>

#include <fstream>
#include <sstream>
#include <string>

#include "dem/config.hpp"

namespace dem::detail {

inline toml::table ParseToml(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    std::ostringstream os;
    os << origin << ":" << e.source().begin.line << ": " << e.description();
    throw ConfigError(os.str());
  }
}

inline std::string ReadTextFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace dem::detail
