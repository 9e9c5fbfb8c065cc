# The Python package `dbp`: a pybind11 extension (dbp._dbp) with the planner, every stage and,
# with DBP_BUILD_SIM, the validation world (dbp.sim), plus the pure-Python files and type stubs
# of python/dbp/. The package is assembled in <build>/python/dbp/, so that
# PYTHONPATH=<build>/python imports it from the build tree; `cmake --install` copies it into the
# interpreter's site directory (DBP_PYTHON_INSTALL_DIR overrides).
#
# The interpreter: Python3_EXECUTABLE when given, else the first `python3` on PATH (then
# /usr/bin/python3) that can import numpy (Debian: python3-numpy), so that a python3 of another
# installation earlier on PATH without numpy is passed over.

if(NOT Python3_EXECUTABLE)
  find_program(_dbp_path_python3 NAMES python3 NO_CACHE)
  foreach(candidate IN ITEMS ${_dbp_path_python3} /usr/bin/python3)
    if(EXISTS "${candidate}")
      execute_process(COMMAND "${candidate}" -c "import numpy" RESULT_VARIABLE _dbp_numpy_rc
                      OUTPUT_QUIET ERROR_QUIET)
      if(_dbp_numpy_rc EQUAL 0)
        # The real interpreter behind a launcher script or symlink.
        execute_process(COMMAND "${candidate}" -c "import sys; print(sys.executable)"
                        OUTPUT_VARIABLE _dbp_python_exe OUTPUT_STRIP_TRAILING_WHITESPACE)
        set(Python3_EXECUTABLE "${_dbp_python_exe}" CACHE FILEPATH "Python interpreter of dbp")
        break()
      endif()
    endif()
  endforeach()
endif()
find_package(Python3 3.9 COMPONENTS Interpreter Development.Module NumPy)
if(NOT Python3_FOUND OR NOT Python3_NumPy_FOUND)
  message(FATAL_ERROR
    "DBP_BUILD_PYTHON=ON needs a Python 3 interpreter with its headers and numpy "
    "(Debian: python3-dev python3-numpy pybind11-dev python3-pytest, see ci/install-deps.sh); "
    "give -DPython3_EXECUTABLE=... or configure with -DDBP_BUILD_PYTHON=OFF")
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.6 CONFIG REQUIRED)

set(_dbp_py_dir ${PROJECT_BINARY_DIR}/python/dbp)
set(_dbp_py_sources src/module.cpp src/convert.cpp src/options.cpp src/planner.cpp)
if(TARGET dbpsim)
  list(APPEND _dbp_py_sources src/sim.cpp)
endif()
# NO_EXTRAS: no link-time optimisation (it doubled the module's build time for a thin binding
# layer) and no stripping; symbols stay hidden.
pybind11_add_module(dbp_python MODULE NO_EXTRAS ${_dbp_py_sources})
set_target_properties(dbp_python PROPERTIES OUTPUT_NAME _dbp LIBRARY_OUTPUT_DIRECTORY ${_dbp_py_dir})
target_link_libraries(dbp_python PRIVATE dbp::dbp opencv_imgcodecs yaml-cpp)
if(TARGET dbpsim)
  # The extension is a shared object: the static simulation library must be position independent
  # (libdbp already is).
  set_target_properties(dbpsim PROPERTIES POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(dbp_python PRIVATE dbp::sim)
  target_compile_definitions(dbp_python PRIVATE DBP_PYTHON_WITH_SIM=1)
endif()
target_compile_definitions(dbp_python PRIVATE DBP_VERSION="${PROJECT_VERSION}")
dbp_set_warnings(dbp_python)

# The pure-Python part of the package, copied next to the extension at build time.
set(_dbp_py_files __init__.py __init__.pyi py.typed)
if(TARGET dbpsim)
  list(APPEND _dbp_py_files sim.py sim.pyi)
endif()
set(_dbp_py_outputs)
foreach(file IN LISTS _dbp_py_files)
  add_custom_command(OUTPUT ${_dbp_py_dir}/${file}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/dbp/${file} ${_dbp_py_dir}/${file}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dbp/${file})
  list(APPEND _dbp_py_outputs ${_dbp_py_dir}/${file})
endforeach()
add_custom_target(dbp_python_files ALL DEPENDS ${_dbp_py_outputs})
add_dependencies(dbp_python dbp_python_files)

if(NOT DBP_PYTHON_INSTALL_DIR)
  # The interpreter's site directory relative to its install base, e.g. lib/python3.11/dist-packages
  # for Debian's python3 under /usr/local (its "posix_local" scheme), which is on its sys.path.
  execute_process(
    COMMAND ${Python3_EXECUTABLE} -c
      "import os, sysconfig; s = sysconfig.get_default_scheme(); b = sysconfig.get_config_var('platbase'); b = os.path.join(b, 'local') if s == 'posix_local' else b; print(os.path.relpath(sysconfig.get_path('platlib', s), b))"
    OUTPUT_VARIABLE _dbp_site OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(DBP_PYTHON_INSTALL_DIR ${_dbp_site} CACHE STRING
      "Where cmake --install puts the dbp package, relative to the prefix (or absolute)")
endif()
install(TARGETS dbp_python LIBRARY DESTINATION ${DBP_PYTHON_INSTALL_DIR}/dbp)
foreach(file IN LISTS _dbp_py_files)
  install(FILES dbp/${file} DESTINATION ${DBP_PYTHON_INSTALL_DIR}/dbp)
endforeach()

if(DBP_BUILD_TESTS)
  # Two pytest runs: every test file but test_threads.py, and test_threads.py alone with no other
  # test running beside it (it measures whether two planning threads overlap on two cores).
  # Any non-zero pytest status fails the test, so does 5 ("no tests collected").
  set(_dbp_pytest ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider -rs)
  add_test(NAME python_tests
    COMMAND ${_dbp_pytest} --ignore=${CMAKE_CURRENT_SOURCE_DIR}/tests/test_threads.py
            ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  add_test(NAME python_threads_tests
    COMMAND ${_dbp_pytest} ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_threads.py)
  set(_dbp_py_env
    "PYTHONPATH=${PROJECT_BINARY_DIR}/python"
    "DBP_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
    "PYTHONDONTWRITEBYTECODE=1")
  # Empty when the tool is not built: the tests comparing with it are then skipped.
  set(_dbp_cli "")
  set(_dbp_sim_cli "")
  if(TARGET dbp_cli)
    set(_dbp_cli "$<TARGET_FILE:dbp_cli>")
  endif()
  if(TARGET dbp_sim_cli)
    set(_dbp_sim_cli "$<TARGET_FILE:dbp_sim_cli>")
  endif()
  list(APPEND _dbp_py_env "DBP_CLI=${_dbp_cli}" "DBP_SIM_CLI=${_dbp_sim_cli}")
  if(DBP_SANITIZE)
    # The interpreter is not instrumented: the sanitizer runtimes must be loaded first. Python's
    # own allocations are not freed at exit, so leak checking stays off for these tests.
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so
                    OUTPUT_VARIABLE _dbp_asan OUTPUT_STRIP_TRAILING_WHITESPACE)
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libubsan.so
                    OUTPUT_VARIABLE _dbp_ubsan OUTPUT_STRIP_TRAILING_WHITESPACE)
    list(APPEND _dbp_py_env "LD_PRELOAD=${_dbp_asan}:${_dbp_ubsan}"
         "ASAN_OPTIONS=detect_leaks=0:halt_on_error=1:abort_on_error=1"
         "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
  endif()
  set_tests_properties(python_tests python_threads_tests PROPERTIES
                       LABELS unit ENVIRONMENT "${_dbp_py_env}" TIMEOUT 300)
  set_tests_properties(python_threads_tests PROPERTIES RUN_SERIAL ON)
endif()
