// OptionsClass: an options struct (or any plain struct of fields) as a Python class with keyword
// construction, validate(), to_dict(), repr and equality. Shared by every part of the extension.
#pragma once

#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <pybind11/pybind11.h>

#include "convert.h"

namespace dbp::python {

// Sets the fields of the options object `self` from `values` (a dict). `prefix` names self in
// messages ("dbscan"). A dict given for a field that is itself an options object sets that
// object's fields.
inline void SetFields(const py::object& self, const py::dict& values, const std::string& prefix) {
  const py::tuple fields = self.attr("_fields");
  for (const auto& item : values) {
    const std::string key = py::str(item.first).cast<std::string>();
    const std::string field = prefix.empty() ? key : prefix + "." + key;
    bool known = false;
    for (const py::handle f : fields) known = known || f.cast<std::string>() == key;
    if (!known) {
      std::string names;
      for (const py::handle f : fields)
        names += (names.empty() ? "" : ", ") + f.cast<std::string>();
      throw py::type_error(field + ": unknown option (" +
                           py::str(py::type::handle_of(self).attr("__name__")).cast<std::string>() +
                           " has " + names + ")");
    }
    const py::object current = self.attr(key.c_str());
    if (py::isinstance<py::dict>(item.second) && py::hasattr(current, "_fields")) {
      SetFields(current, item.second.cast<py::dict>(), field);
      continue;
    }
    try {
      self.attr(key.c_str()) = item.second;
    } catch (py::error_already_set& e) {
      if (!e.matches(PyExc_TypeError)) throw;
      throw py::type_error(
          field + ": cannot be " + Repr(item.second) + " (expected " +
          py::str(py::type::handle_of(current).attr("__name__")).cast<std::string>() + ")");
    }
  }
}

inline py::dict ToDict(const py::object& self) {
  py::dict out;
  for (const py::handle f : self.attr("_fields").cast<py::tuple>()) {
    const py::object value = self.attr(f);
    out[f] = py::hasattr(value, "_fields") ? py::object(ToDict(value)) : value;
  }
  return out;
}

// An options class: fields first (field / property), then Finish adds __init__(**kwargs),
// validate(), to_dict(), __repr__ and __eq__.
template <typename T>
class OptionsClass {
 public:
  OptionsClass(py::module_& m, const char* name, std::string prefix, const char* doc)
      : cls_(m, name, doc), prefix_(std::move(prefix)) {}

  template <typename M>
  OptionsClass& Field(const char* name, M T::*member, const char* doc) {
    cls_.def_readwrite(name, member, doc);
    fields_.push_back(name);
    return *this;
  }
  template <typename Get, typename Set>
  OptionsClass& Property(const char* name, Get get, Set set, const char* doc) {
    cls_.def_property(name, get, set, doc);
    fields_.push_back(name);
    return *this;
  }

  py::class_<T>& Finish(void (*validate)(const T&), bool comparable = true) {
    cls_.attr("_fields") = py::tuple(py::cast(fields_));
    const std::string prefix = prefix_;
    cls_.def(py::init([prefix, validate](const py::kwargs& kwargs) {
               py::object self = py::cast(T());
               SetFields(self, kwargs, prefix);
               T out = self.cast<T>();
               validate(out);
               return out;
             }),
             "Keyword construction: every field defaults to the library's default; a bad value "
             "raises ValueError naming the field and the value.");
    cls_.def(
        "validate", [validate](const T& self) { validate(self); },
        "Raises ValueError naming the first bad field and its value.");
    cls_.def(
        "to_dict", [](const py::object& self) { return ToDict(self); },
        "The fields as a dict (nested options as dicts).");
    cls_.def("__repr__", [](const py::object& self) {
      std::ostringstream os;
      os << py::str(py::type::handle_of(self).attr("__name__")).cast<std::string>() << "(";
      bool first = true;
      for (const py::handle f : self.attr("_fields").cast<py::tuple>()) {
        os << (first ? "" : ", ") << f.cast<std::string>() << "=" << Repr(self.attr(f));
        first = false;
      }
      os << ")";
      return os.str();
    });
    if (comparable) {
      cls_.def("__eq__", [](const py::object& a, const py::object& b) {
        return py::type::handle_of(a).is(py::type::handle_of(b)) && ToDict(a).equal(ToDict(b));
      });
    }
    cls_.def("__copy__", [](const T& self) { return T(self); });
    cls_.def("__deepcopy__", [](const T& self, const py::dict&) { return T(self); });
    return cls_;
  }

 private:
  py::class_<T> cls_;
  std::string prefix_;
  std::vector<std::string> fields_;
};

template <typename T>
void CallValidate(const T& options) {
  options.Validate();
}

}  // namespace dbp::python
