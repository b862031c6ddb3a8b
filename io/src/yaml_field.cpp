#include "racer/io/yaml_field.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "racer/datasets/dataset.h"

namespace racer::io {
namespace {

// Duplicate keys are an error (yaml-cpp keeps both and `node[key]` silently returns the first).
// Aliases share nodes, so a small file can expand to exponentially many ("billion laughs"): the
// walk counts nodes and stops at kMaxYamlNodes.
constexpr long kMaxYamlNodes = 1000000;

void checkDuplicateKeys(const YAML::Node& node, const std::string& file, const std::string& path,
                        int depth, long* visited) {
  if (++*visited > kMaxYamlNodes)
    throw InputError(file + ": more than " + std::to_string(kMaxYamlNodes) +
                     " values once aliases are expanded");
  if (depth > kMaxYamlDepth)
    throw InputError(file + ": " + (path.empty() ? "(top level)" : path) + ": nested deeper than " +
                     std::to_string(kMaxYamlDepth) + " levels");
  if (node.IsMap()) {
    std::set<std::string> seen;
    for (const auto& entry : node) {
      const std::string key = entry.first.IsScalar() ? entry.first.Scalar() : "(complex key)";
      const std::string child = path.empty() ? key : path + "." + key;
      if (!entry.first.IsScalar())
        throw InputError(file + ": " + (path.empty() ? "(top level)" : path) +
                         ": keys must be plain strings");
      if (!seen.insert(key).second) throw InputError(file + ": " + child + ": duplicate key");
      checkDuplicateKeys(entry.second, file, child, depth + 1, visited);
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i)
      checkDuplicateKeys(node[i], file, path + "[" + std::to_string(i) + "]", depth + 1, visited);
  }
}

}  // namespace

std::string readInputFile(const std::string& file, std::size_t max_bytes) {
  std::string text, why;
  if (!datasets::readRegularFile(file, max_bytes, &text, &why))
    throw InputError(datasets::sanitizeUtf8(file) + ": " + why);
  return text;
}

YamlField::YamlField(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {}

YamlField YamlField::loadFile(const std::string& file) {
  const std::string text = readInputFile(file, kMaxYamlFileBytes);
  std::size_t bad = 0;
  if (!datasets::isValidUtf8(text, &bad))
    throw InputError(datasets::sanitizeUtf8(file) + ": line " +
                     std::to_string(1 + std::count(text.begin(), text.begin() + bad, '\n')) +
                     ": invalid UTF-8 (YAML files must be UTF-8)");
  return loadText(text, file);
}

YamlField YamlField::loadText(const std::string& text, const std::string& file) {
  try {
    YAML::Node root = YAML::Load(text);
    if (!root.IsMap()) throw InputError(file + ": top level must be a map of keys");
    long visited = 0;
    checkDuplicateKeys(root, file, "", 0, &visited);
    return YamlField(root, file, "");
  } catch (const YAML::Exception& e) {
    throw InputError(file + ": invalid YAML at line " + std::to_string(e.mark.line + 1) + ": " +
                     oneLine(e.msg));
  }
}

std::string oneLine(const std::string& text) {
  std::string out = datasets::sanitizeUtf8(text);
  for (char& c : out)
    if (c == '\n' || c == '\r') c = ' ';
  return out;
}

std::string YamlField::directory() const {
  const auto slash = file_.find_last_of('/');
  return slash == std::string::npos ? std::string() : file_.substr(0, slash + 1);
}

std::string YamlField::asFilePath() const {
  const std::string name = asString();
  const std::string path = name.empty() || name[0] == '/' ? name : directory() + name;
  std::string why;
  if (!datasets::isRegularFile(path, &why)) fail(path + ": " + why);
  return path;
}

void YamlField::fail(const std::string& reason) const {
  throw InputError(
      oneLine(file_ + ": " + (path_.empty() ? std::string("(top level)") : path_) + ": " + reason));
}

bool YamlField::has(const std::string& key) const {
  return node_.IsMap() && node_[key] && !node_[key].IsNull();
}

YamlField YamlField::operator[](const std::string& key) const {
  const std::string child = path_.empty() ? key : path_ + "." + key;
  if (!node_.IsMap()) fail("expected a map with key '" + key + "'");
  YAML::Node n = node_[key];
  if (!n || n.IsNull()) YamlField(n, file_, child).fail("missing");
  return YamlField(n, file_, child);
}

std::optional<YamlField> YamlField::optional(const std::string& key) const {
  if (!has(key)) return std::nullopt;
  return (*this)[key];
}

double YamlField::asDouble() const {
  if (!node_.IsScalar()) fail("expected a number");
  double v = 0.0;
  try {
    v = node_.as<double>();
  } catch (const YAML::Exception&) {
    fail("expected a number, got '" + node_.Scalar() + "'");
  }
  if (!std::isfinite(v)) fail("must be finite, got '" + node_.Scalar() + "'");
  return v;
}

double YamlField::asDoubleIn(double lo, double hi) const {
  const double v = asDouble();
  if (!(v >= lo && v <= hi))
    fail("must be in [" + formatNumber(lo) + ", " + formatNumber(hi) + "], got " + node_.Scalar());
  return v;
}

Eigen::Vector3d YamlField::asVector3In(double max_abs) const {
  const Eigen::Vector3d v = asVector3();
  if (!(v.cwiseAbs().maxCoeff() <= max_abs))
    fail("components must be within +-" + formatNumber(max_abs));
  return v;
}

std::string formatNumber(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

double YamlField::asPositive() const {
  const double v = asDouble();
  if (!(v > 0.0)) fail("must be > 0, got " + node_.Scalar());
  return v;
}

int YamlField::asInt() const {
  if (!node_.IsScalar()) fail("expected an integer");
  try {
    return node_.as<int>();
  } catch (const YAML::Exception&) {
    fail("expected an integer, got '" + node_.Scalar() + "'");
  }
}

bool YamlField::asBool() const {
  if (!node_.IsScalar()) fail("expected true or false");
  try {
    return node_.as<bool>();
  } catch (const YAML::Exception&) {
    fail("expected true or false, got '" + node_.Scalar() + "'");
  }
}

std::string YamlField::asString() const {
  if (!node_.IsScalar()) fail("expected a string");
  return node_.Scalar();
}

std::vector<YamlField> YamlField::asSequence() const {
  if (!node_.IsSequence()) fail("expected a list");
  std::vector<YamlField> out;
  out.reserve(node_.size());
  for (std::size_t i = 0; i < node_.size(); ++i)
    out.emplace_back(node_[i], file_, path_ + "[" + std::to_string(i) + "]");
  return out;
}

Eigen::VectorXd YamlField::asVector(int expected_size) const {
  if (!node_.IsSequence()) fail("expected a list of numbers");
  const int n = static_cast<int>(node_.size());
  if (expected_size >= 0 && n != expected_size)
    fail("expected " + std::to_string(expected_size) + " numbers, got " + std::to_string(n));
  Eigen::VectorXd v(n);
  const auto items = asSequence();
  for (int i = 0; i < n; ++i) v[i] = items[i].asDouble();
  return v;
}

Eigen::Vector3d YamlField::asVector3() const { return asVector(3); }

Eigen::MatrixXd YamlField::asMatrix(int expected_rows, int cols) const {
  if (!node_.IsSequence()) fail("expected a list of rows");
  const int rows = static_cast<int>(node_.size());
  if (expected_rows >= 0 && rows != expected_rows)
    fail("expected " + std::to_string(expected_rows) + " rows, got " + std::to_string(rows));
  Eigen::MatrixXd m(rows, cols);
  const auto items = asSequence();
  for (int r = 0; r < rows; ++r) m.row(r) = items[r].asVector(cols).transpose();
  return m;
}

double YamlField::doubleOr(const std::string& key, double fallback) const {
  return has(key) ? (*this)[key].asDouble() : fallback;
}
int YamlField::intOr(const std::string& key, int fallback) const {
  return has(key) ? (*this)[key].asInt() : fallback;
}
bool YamlField::boolOr(const std::string& key, bool fallback) const {
  return has(key) ? (*this)[key].asBool() : fallback;
}
std::string YamlField::stringOr(const std::string& key, const std::string& fallback) const {
  return has(key) ? (*this)[key].asString() : fallback;
}

}  // namespace racer::io
