// Reading a node's parameters the way every node of the stack does: the value, or the fallback,
// logged at start-up either way (franka_ros's habit), and refused loudly when it is of the wrong
// type, out of range or unknown to the node.
//
//   const int horizon = rope_common::loggedParam(pnh, "horizon", 10, rope_common::atLeast(1));
//   ...
//   rope_common::rejectUnknownParams(pnh);  // after the last read: a misspelt key is an error
#pragma once

#include <algorithm>
#include <functional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <ros/ros.h>
#include <xmlrpcpp/XmlRpcValue.h>

namespace rope_common {

/// A parameter of the wrong type, out of range, or not one the node reads; the message names it
/// and its value.
class ParamError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// What a value must satisfy beside its type, and how to say it ("at least 1").
template <typename T>
struct ParamCheck {
  std::function<bool(const T&)> ok;
  std::string expected;
};

namespace detail {

/// The private names this process read (its node's), for rejectUnknownParams.
inline std::set<std::string>& readNames() {
  static std::set<std::string> names;
  return names;
}

inline std::string shownName(const std::string& name) {
  return !name.empty() && name[0] == '/' ? name : "~" + name;
}

template <typename T>
std::string text(const T& value) {
  std::ostringstream out;
  out << std::boolalpha << value;
  return out.str();
}

inline std::string text(const std::string& value) { return "'" + value + "'"; }

template <typename T>
std::string text(const std::vector<T>& values) {
  std::string out = "[";
  for (size_t i = 0; i < values.size(); ++i) out += (i ? ", " : "") + text(values[i]);
  return out + "]";
}

inline const char* typeName(XmlRpc::XmlRpcValue::Type type) {
  using V = XmlRpc::XmlRpcValue;
  switch (type) {
    case V::TypeBoolean:
      return "a bool";
    case V::TypeInt:
      return "an integer";
    case V::TypeDouble:
      return "a number";
    case V::TypeString:
      return "a string";
    case V::TypeArray:
      return "a list";
    case V::TypeStruct:
      return "a dictionary";
    default:
      return "a value of another type";
  }
}

inline std::string shownValue(XmlRpc::XmlRpcValue& value) {
  std::ostringstream out;
  if (value.getType() == XmlRpc::XmlRpcValue::TypeString)
    out << "'" << static_cast<std::string&>(value) << "'";
  else if (value.getType() == XmlRpc::XmlRpcValue::TypeBoolean)
    out << (static_cast<bool>(value) ? "true" : "false");
  else
    value.write(out);
  return out.str() + " (" + typeName(value.getType()) + ")";
}

// Each supported type: its name in messages and the conversion from XmlRpc (false: wrong type).
template <typename T>
struct Kind;

template <>
struct Kind<bool> {
  static constexpr const char* name = "a bool (true or false)";
  static bool from(XmlRpc::XmlRpcValue& v, bool& out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeBoolean) return false;
    out = static_cast<bool>(v);
    return true;
  }
};

template <>
struct Kind<int> {
  static constexpr const char* name = "an integer";
  static bool from(XmlRpc::XmlRpcValue& v, int& out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeInt) return false;
    out = static_cast<int>(v);
    return true;
  }
};

template <>
struct Kind<double> {
  static constexpr const char* name = "a number";
  static constexpr const char* plural = "numbers";
  static bool from(XmlRpc::XmlRpcValue& v, double& out) {
    if (v.getType() == XmlRpc::XmlRpcValue::TypeDouble) {
      out = static_cast<double>(v);
      return true;
    }
    if (v.getType() == XmlRpc::XmlRpcValue::TypeInt) {  // YAML's 1 for 1.0
      out = static_cast<int>(v);
      return true;
    }
    return false;
  }
};

template <>
struct Kind<std::string> {
  static constexpr const char* name = "a string";
  static constexpr const char* plural = "strings";
  static bool from(XmlRpc::XmlRpcValue& v, std::string& out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeString) return false;
    out = static_cast<std::string&>(v);
    return true;
  }
};

template <typename E>
struct Kind<std::vector<E>> {
  static std::string listName() { return std::string("a list of ") + Kind<E>::plural; }
  static bool from(XmlRpc::XmlRpcValue& v, std::vector<E>& out) {
    if (v.getType() != XmlRpc::XmlRpcValue::TypeArray) return false;
    out.assign(v.size(), E{});
    for (int i = 0; i < v.size(); ++i)
      if (!Kind<E>::from(v[i], out[i])) return false;
    return true;
  }
};

template <typename T>
std::string kindName() {
  return Kind<T>::name;
}

template <>
inline std::string kindName<std::vector<double>>() {
  return Kind<std::vector<double>>::listName();
}

template <>
inline std::string kindName<std::vector<std::string>>() {
  return Kind<std::vector<std::string>>::listName();
}

}  // namespace detail

/// Marks `name` (private) as read by this node through other means than loggedParam, so that
/// rejectUnknownParams accepts it.
inline void noteParam(const std::string& name) {
  if (name.empty() || name[0] != '/') detail::readNames().insert(name);
}

/// `name` from `nh` (`~name` from a private handle; a name starting with '/' is global), or
/// `fallback` when it is not set; logs "~name = value" (and "(default)"). Throws ParamError naming
/// the parameter and its value when it is set to a value of another type (an integer is taken
/// for a double) or fails `check`.
template <typename T>
T loggedParam(const ros::NodeHandle& nh, const std::string& name, const T& fallback,
              const ParamCheck<T>& check = {}) {
  noteParam(name);
  const std::string shown = detail::shownName(name);
  XmlRpc::XmlRpcValue raw;
  T value = fallback;
  const bool set = nh.getParam(name, raw);
  if (set && !detail::Kind<T>::from(raw, value))
    throw ParamError(shown + " is " + detail::shownValue(raw) + ", expected " +
                     detail::kindName<T>());
  if (check.ok && !check.ok(value))
    throw ParamError(shown + " is " + detail::text(value) + ", expected " + check.expected);
  ROS_INFO_STREAM(shown << " = " << detail::text(value) << (set ? "" : " (default)"));
  return value;
}

/// Checks for loggedParam.
template <typename T>
ParamCheck<T> atLeast(T low) {
  return {[low](const T& v) { return v >= low; }, "at least " + detail::text(low)};
}

template <typename T>
ParamCheck<T> above(T low) {
  return {[low](const T& v) { return v > low; }, "above " + detail::text(low)};
}

template <typename T>
ParamCheck<T> between(T low, T high) {
  return {[low, high](const T& v) { return v >= low && v <= high; },
          "in [" + detail::text(low) + ", " + detail::text(high) + "]"};
}

inline ParamCheck<std::string> oneOf(const std::vector<std::string>& choices) {
  std::string expected = "one of";
  for (const auto& c : choices) expected += " '" + c + "'";
  return {[choices](const std::string& v) {
            return std::find(choices.begin(), choices.end(), v) != choices.end();
          },
          expected};
}

/// The private parameters set for this node that it never read (through loggedParam or
/// noteParam), as "~name"; a dictionary counts by its top key.
inline std::vector<std::string> unknownParams(const ros::NodeHandle& pnh) {
  std::vector<std::string> all;
  ros::param::getParamNames(all);
  const std::string prefix = pnh.getNamespace() + "/";
  std::set<std::string> unknown;
  for (const auto& full : all) {
    if (full.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string key =
        full.substr(prefix.size(), full.find('/', prefix.size()) - prefix.size());
    if (!detail::readNames().count(key)) unknown.insert("~" + key);
  }
  return {unknown.begin(), unknown.end()};
}

/// Throws ParamError naming every private parameter that this node does not read (a misspelt key
/// would otherwise leave its default in place without a word), with the names it does read.
inline void rejectUnknownParams(const ros::NodeHandle& pnh) {
  const std::vector<std::string> unknown = unknownParams(pnh);
  if (unknown.empty()) return;
  std::string message = "unknown parameter";
  message += unknown.size() > 1 ? "s" : "";
  for (const auto& name : unknown) message += " " + name;
  message += " (not read by this node; it reads";
  for (const auto& name : detail::readNames()) message += " ~" + name;
  throw ParamError(message + ")");
}

}  // namespace rope_common
