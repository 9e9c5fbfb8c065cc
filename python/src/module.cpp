// The extension module dbp._dbp; the package dbp (python/dbp/__init__.py) re-exports it.
//
// Errors: std::invalid_argument from the library (bad options, images, values) becomes
// ValueError with the library's message; dbp::IoError (a file) becomes dbp.IoError, a subclass
// of OSError; a failed internal check (std::logic_error) becomes RuntimeError.
#include <pybind11/pybind11.h>

#include "bindings.h"
#include "dbp/io.h"

namespace py = pybind11;

PYBIND11_MODULE(_dbp, m) {
  m.doc() = "DBP: depth-difference-image bin picking (Jo & Song 2020), the C++ core of dbp";
  m.attr("__version__") = DBP_VERSION;

  static py::exception<dbp::IoError> io_error(m, "IoError", PyExc_OSError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const dbp::IoError& e) {
      io_error(e.what());
    }
  });

  dbp::python::BindOptions(m);
  dbp::python::BindPlanner(m);
#ifdef DBP_PYTHON_WITH_SIM
  py::module_ sim = m.def_submodule("sim", "The Bullet validation world (dbp/sim/*.h)");
  dbp::python::BindSim(sim);
  m.attr("has_sim") = true;
#else
  m.attr("has_sim") = false;
#endif
}
