#include "racer/apps/yaml_field.h"

#include <cmath>
#include <fstream>

namespace racer::apps {

YamlField::YamlField(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {}

YamlField YamlField::loadFile(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file + ": cannot open file");
  try {
    YAML::Node root = YAML::LoadFile(file);
    if (!root.IsMap()) throw InputError(file + ": top level must be a map of keys");
    return YamlField(root, file, "");
  } catch (const YAML::Exception& e) {
    throw InputError(file + ": invalid YAML at line " + std::to_string(e.mark.line + 1) + ": " +
                     e.msg);
  }
}

std::string YamlField::directory() const {
  const auto slash = file_.find_last_of('/');
  return slash == std::string::npos ? std::string() : file_.substr(0, slash + 1);
}

void YamlField::fail(const std::string& reason) const {
  throw InputError(file_ + ": " + (path_.empty() ? std::string("(top level)") : path_) + ": " +
                   reason);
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

}  // namespace racer::apps
