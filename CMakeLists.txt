cmake_minimum_required(VERSION 3.20)
project(fes VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()

option(FES_BUILD_TESTS "build the unit and CLI tests" ON)
option(FES_BUILD_CLI "build the fes command" ON)
option(FES_WERROR "treat warnings as errors" OFF)
option(FES_OPENMP "evaluate PSO swarms in parallel with OpenMP" ON)
option(FES_STATIC_CLI "link the fes command statically (docs/benchmarks.md: start-up)" ON)
set(FES_SANITIZE "" CACHE STRING "sanitizers, e.g. address,undefined")
option(FES_FUZZ "build the libFuzzer harnesses in fuzz/ (clang; see make fuzz)" OFF)

include(GNUInstallDirs)

set(FES_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion
    -Wstrict-prototypes -Wmissing-prototypes -Wvla -Wdouble-promotion)
if(FES_WERROR)
  list(APPEND FES_WARNINGS -Werror)
endif()
# Same bits on every machine: no fused multiply-add contraction.
add_compile_options(-ffp-contract=off)
if(FES_SANITIZE)
  add_compile_options(-fsanitize=${FES_SANITIZE} -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${FES_SANITIZE})
endif()
if(FES_FUZZ)
  # Coverage feedback for the fuzzers from the library's code too.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(GSL REQUIRED IMPORTED_TARGET gsl)
pkg_check_modules(JANSSON REQUIRED IMPORTED_TARGET jansson)
# The live view's HTTP server (cli/view.c, docs/view.md); without it --view
# is refused and the rest builds.
pkg_check_modules(MHD IMPORTED_TARGET libmicrohttpd)
if(FES_OPENMP)
  find_package(OpenMP COMPONENTS C)
endif()

# ---- the library ----
file(GLOB FES_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/*.c)
add_library(fes STATIC ${FES_SOURCES})
target_include_directories(fes
  PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_compile_options(fes PRIVATE ${FES_WARNINGS} -fvisibility=hidden)
# pthread_once (src/base.c): fits run on several threads at once.
find_package(Threads REQUIRED)
target_link_libraries(fes PUBLIC PkgConfig::GSL PkgConfig::JANSSON m Threads::Threads)
if(OpenMP_C_FOUND)
  target_link_libraries(fes PUBLIC OpenMP::OpenMP_C)
  target_compile_definitions(fes PRIVATE FES_HAVE_OPENMP=1)
endif()
set_target_properties(fes PROPERTIES POSITION_INDEPENDENT_CODE ON)

# ---- the command ----
if(FES_BUILD_CLI)
  file(GLOB FES_CLI_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/cli/*.c)
  if(MHD_FOUND)
    list(REMOVE_ITEM FES_CLI_SOURCES ${PROJECT_SOURCE_DIR}/cli/view_none.c)
  else()
    list(REMOVE_ITEM FES_CLI_SOURCES ${PROJECT_SOURCE_DIR}/cli/view.c)
    message(STATUS "fes: no live view (libmicrohttpd not found; scripts/deps.sh installs it)")
  endif()
  # The live view's page, embedded: cli/assets/ and uPlot from the npm
  # registry (scripts/deps.sh installs it into build/npm; here too, once, if
  # npm is there). Without uPlot the page says the chart is unavailable.
  set(FES_UPLOT_DIST ${PROJECT_BINARY_DIR}/npm/node_modules/uplot/dist)
  if(NOT EXISTS ${FES_UPLOT_DIST}/uPlot.iife.min.js)
    find_program(FES_NPM npm)
    if(FES_NPM)
      execute_process(COMMAND ${FES_NPM} install --no-audit --no-fund --silent
                      --prefix ${PROJECT_BINARY_DIR}/npm uplot@1.6.32
                      TIMEOUT 180 RESULT_VARIABLE npm_rc OUTPUT_QUIET ERROR_QUIET)
    endif()
    if(NOT EXISTS ${FES_UPLOT_DIST}/uPlot.iife.min.js)
      message(STATUS "fes: uPlot not installed (npm unavailable): the live view has no chart")
    endif()
  endif()
  set(FES_VIEW_ASSETS
    "index_html=${PROJECT_SOURCE_DIR}/cli/assets/index.html|view_js=${PROJECT_SOURCE_DIR}/cli/assets/view.js|view_css=${PROJECT_SOURCE_DIR}/cli/assets/view.css|uplot_js=${FES_UPLOT_DIST}/uPlot.iife.min.js|uplot_css=${FES_UPLOT_DIST}/uPlot.min.css")
  set(FES_VIEW_ASSET_FILES ${PROJECT_SOURCE_DIR}/cli/assets/index.html
    ${PROJECT_SOURCE_DIR}/cli/assets/view.js ${PROJECT_SOURCE_DIR}/cli/assets/view.css)
  if(EXISTS ${FES_UPLOT_DIST}/uPlot.iife.min.js)
    list(APPEND FES_VIEW_ASSET_FILES ${FES_UPLOT_DIST}/uPlot.iife.min.js
         ${FES_UPLOT_DIST}/uPlot.min.css)
  endif()
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/view_assets.c
    COMMAND ${CMAKE_COMMAND} -DOUT=${PROJECT_BINARY_DIR}/view_assets.c
            "-DASSETS=${FES_VIEW_ASSETS}" -P ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    DEPENDS ${FES_VIEW_ASSET_FILES} ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    COMMENT "embedding the live view's page" VERBATIM)
  list(APPEND FES_CLI_SOURCES ${PROJECT_BINARY_DIR}/view_assets.c)
  add_executable(fes_cli ${FES_CLI_SOURCES})
  set_target_properties(fes_cli PROPERTIES OUTPUT_NAME fes
                        RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
  # Public headers only: the command sees the library as a user does.
  target_include_directories(fes_cli PRIVATE ${PROJECT_SOURCE_DIR}/cli)
  target_compile_options(fes_cli PRIVATE ${FES_WARNINGS})
  target_compile_definitions(fes_cli PRIVATE
    FES_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
    FES_INSTALLED_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/fes/data")
  # fes plant's simulated stimulator runs on its own thread.
  find_package(Threads REQUIRED)
  # Loading and relocating libgsl, libgomp, libjansson and libc took more
  # time than all the work of a short run: a static command starts as fast
  # as an empty process. Not under sanitizers, and not for valgrind, which
  # cannot see the heap of a static binary (`make valgrind` builds with
  # -DFES_STATIC_CLI=OFF).
  find_library(FES_GSL_A libgsl.a)
  find_library(FES_JANSSON_A libjansson.a)
  # The live view loads libmicrohttpd with dlopen when --view is given (its
  # GnuTLS would cost every start-up some 5 ms), which a static binary
  # cannot do: with the view, the libraries are static but glibc.
  if(MHD_FOUND)
    target_include_directories(fes_cli PRIVATE ${MHD_INCLUDE_DIRS})
    target_link_libraries(fes_cli PRIVATE ${CMAKE_DL_LIBS})
  endif()
  if(FES_STATIC_CLI AND NOT FES_SANITIZE AND NOT FES_FUZZ AND FES_GSL_A AND FES_JANSSON_A)
    add_dependencies(fes_cli fes)
    target_include_directories(fes_cli PRIVATE ${PROJECT_SOURCE_DIR}/include ${GSL_INCLUDE_DIRS}
                                               ${JANSSON_INCLUDE_DIRS})
    if(MHD_FOUND)
      target_link_libraries(fes_cli PRIVATE $<TARGET_FILE:fes> -Wl,-Bstatic ${JANSSON_STATIC_LDFLAGS}
                                            -lgsl -lgslcblas -Wl,-Bdynamic -lm Threads::Threads)
    else()
      target_link_options(fes_cli PRIVATE -static)
      target_link_libraries(fes_cli PRIVATE $<TARGET_FILE:fes> ${JANSSON_STATIC_LDFLAGS}
                                            ${GSL_STATIC_LDFLAGS} Threads::Threads)
    endif()
    if(OpenMP_C_FOUND)
      target_compile_options(fes_cli PRIVATE ${OpenMP_C_FLAGS})
      target_link_options(fes_cli PRIVATE ${OpenMP_C_FLAGS})
    endif()
  else()
    target_link_libraries(fes_cli PRIVATE fes Threads::Threads)
  endif()
  install(TARGETS fes_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# ---- benchmarks: one executable per bench/bench_*.c, run by `make bench` ----
file(GLOB FES_BENCHES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/bench_*.c)
foreach(src ${FES_BENCHES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} ${PROJECT_SOURCE_DIR}/tests/ref_ding.c)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src
                                             ${PROJECT_SOURCE_DIR}/bench
                                             ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(${name} PRIVATE ${FES_WARNINGS})
  target_link_libraries(${name} PRIVATE fes)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                        ${PROJECT_BINARY_DIR}/bench)
endforeach()

# ---- fuzz harnesses: fuzz_<target>, run by scripts/fuzz.sh ----
if(FES_FUZZ)
  foreach(target spec csv json ref proto sm2 sm4 gptext view)
    add_executable(fuzz_${target} ${PROJECT_SOURCE_DIR}/fuzz/fuzz_${target}.c
                   ${PROJECT_SOURCE_DIR}/fuzz/fuzz_util.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_abort.c)
    target_include_directories(fuzz_${target} PRIVATE ${PROJECT_SOURCE_DIR}/src
                                                      ${PROJECT_SOURCE_DIR}/fuzz)
    target_compile_options(fuzz_${target} PRIVATE ${FES_WARNINGS} -fsanitize=fuzzer)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${target} PRIVATE fes)
    set_target_properties(fuzz_${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                          ${PROJECT_BINARY_DIR}/fuzz)
  endforeach()
  # the view's request checks are the command's (cli/view_req.c)
  target_sources(fuzz_view PRIVATE ${PROJECT_SOURCE_DIR}/cli/view_req.c)
  target_include_directories(fuzz_view PRIVATE ${PROJECT_SOURCE_DIR}/cli)
endif()

# ---- tests ----
if(FES_BUILD_TESTS)
  enable_testing()
  find_package(cmocka CONFIG REQUIRED)
  add_library(fes_testutil STATIC ${PROJECT_SOURCE_DIR}/tests/test_util.c
              ${PROJECT_SOURCE_DIR}/tests/ref_ding.c ${PROJECT_SOURCE_DIR}/tests/ref_knee.c)
  target_include_directories(fes_testutil PUBLIC ${PROJECT_SOURCE_DIR}/tests
    ${PROJECT_SOURCE_DIR}/src ${CMOCKA_INCLUDE_DIR})
  target_compile_definitions(fes_testutil PUBLIC
    FES_FIXTURES="${PROJECT_SOURCE_DIR}/tests/fixtures")
  target_link_libraries(fes_testutil PUBLIC fes ${CMOCKA_LIBRARIES})

  file(GLOB FES_TESTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/test_*.c)
  list(REMOVE_ITEM FES_TESTS ${PROJECT_SOURCE_DIR}/tests/test_util.c)
  foreach(src ${FES_TESTS})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_compile_options(${name} PRIVATE ${FES_WARNINGS})
    target_link_libraries(${name} PRIVATE fes_testutil)
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                          ${PROJECT_BINARY_DIR}/tests)
    add_test(NAME ${name} COMMAND ${name})
    # ctest runs tests side by side: OpenMP threads that spin at barriers
    # while another process holds the core slow a test down a hundredfold.
    set_tests_properties(${name} PROPERTIES LABELS unit ENVIRONMENT OMP_WAIT_POLICY=PASSIVE)
  endforeach()
  # The fuzz harnesses' entry points, replaying fuzz/corpus and fuzz/regress.
  target_sources(test_fuzz_regress PRIVATE ${PROJECT_SOURCE_DIR}/fuzz/fuzz_spec.c
    ${PROJECT_SOURCE_DIR}/fuzz/fuzz_csv.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_json.c
    ${PROJECT_SOURCE_DIR}/fuzz/fuzz_ref.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_proto.c
    ${PROJECT_SOURCE_DIR}/fuzz/fuzz_sm2.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_sm4.c
    ${PROJECT_SOURCE_DIR}/fuzz/fuzz_gptext.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_view.c
    ${PROJECT_SOURCE_DIR}/cli/view_req.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_util.c)
  target_include_directories(test_fuzz_regress PRIVATE ${PROJECT_SOURCE_DIR}/fuzz
                             ${PROJECT_SOURCE_DIR}/cli)
  # the live view's queue and request checks (library-free, in cli/)
  target_sources(test_view PRIVATE ${PROJECT_SOURCE_DIR}/cli/view_queue.c
                 ${PROJECT_SOURCE_DIR}/cli/view_req.c)
  target_include_directories(test_view PRIVATE ${PROJECT_SOURCE_DIR}/cli)
  target_compile_definitions(test_fuzz_regress PRIVATE FES_FUZZ_REPLAY=1
                             FES_FUZZ_DIR="${PROJECT_SOURCE_DIR}/fuzz")

  # An independent reference solver for the CLI tests (rk8pd).
  add_executable(fes_refsim ${PROJECT_SOURCE_DIR}/tests/tools/refsim.c)
  target_link_libraries(fes_refsim PRIVATE fes_testutil)
  set_target_properties(fes_refsim PROPERTIES RUNTIME_OUTPUT_DIRECTORY
                        ${PROJECT_BINARY_DIR}/tests)

  # CLI tests: every tests/cli/*.sh is one ctest test, run by bash with
  # FES (the binary), REFSIM, FIXTURES and a private scratch directory.
  if(FES_BUILD_CLI)
    file(GLOB FES_CLI_TESTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/tests/cli/*.sh)
    foreach(script ${FES_CLI_TESTS})
      get_filename_component(stem ${script} NAME_WE)
      if(stem MATCHES "^(realtime|device)_")
        set(tname ${stem})
      else()
        set(tname cli_${stem})
      endif()
      add_test(NAME ${tname} COMMAND bash ${script})
      if(tname MATCHES "^(realtime|device)_")
        # real-time loops and stimulators measure time: not beside the heavy tests
        set_tests_properties(${tname} PROPERTIES RUN_SERIAL TRUE)
      endif()
      if(tname MATCHES "^(realtime_view|device_record_view)")
        # no browser (or curl) here: skipped, and ctest says so
        set_tests_properties(${tname} PROPERTIES SKIP_RETURN_CODE 77)
      endif()
      set_tests_properties(${tname} PROPERTIES LABELS cli
        ENVIRONMENT "FES_SANITIZE=${FES_SANITIZE};OMP_WAIT_POLICY=PASSIVE;FES=$<TARGET_FILE:fes_cli>;REFSIM=$<TARGET_FILE:fes_refsim>;FIXTURES=${PROJECT_SOURCE_DIR}/tests/fixtures;SRCDIR=${PROJECT_SOURCE_DIR};SCRATCH=${PROJECT_BINARY_DIR}/scratch/${tname}")
    endforeach()
  endif()
endif()

# ---- install: library, headers, man page, pkg-config, default data ----
install(TARGETS fes ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY include/fes DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
if(EXISTS ${PROJECT_SOURCE_DIR}/docs/fes.1)
  install(FILES docs/fes.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1)
endif()
install(DIRECTORY data/ DESTINATION ${CMAKE_INSTALL_DATADIR}/fes/data)
configure_file(${PROJECT_SOURCE_DIR}/fes.pc.in ${PROJECT_BINARY_DIR}/fes.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/fes.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# ---- the Python module `fes` (python/, docs/python.md): built for Debian's
# python3 into build/python/; its tests (tests/python, pytest) run in the
# plain pass only: a sanitizer build cannot be loaded into an uninstrumented
# interpreter, and valgrind.sh runs the unit and CLI labels only ----
set(FES_PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "the python3 the module is built for")
if(FES_SANITIZE OR FES_FUZZ)
  set(FES_PYTHON_DEFAULT OFF)
else()
  set(FES_PYTHON_DEFAULT ON)
endif()
option(FES_PYTHON "build the Python module (needs python3-dev, python3-numpy)" ${FES_PYTHON_DEFAULT})
if(FES_PYTHON)
  set(Python3_EXECUTABLE ${FES_PYTHON_EXECUTABLE})
  find_package(Python3 COMPONENTS Interpreter Development.Module NumPy)
endif()
if(FES_PYTHON AND Python3_NumPy_FOUND)
  file(GLOB FES_PYTHON_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/python/*.c)
  Python3_add_library(fes_python MODULE WITH_SOABI ${FES_PYTHON_SOURCES})
  set_target_properties(fes_python PROPERTIES OUTPUT_NAME fes
                        LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
  # only PyInit_fes is exported: the files' shared helpers stay inside the .so
  target_compile_options(fes_python PRIVATE ${FES_WARNINGS} -Wno-pedantic -fvisibility=hidden)
  target_link_libraries(fes_python PRIVATE fes Python3::NumPy)
  add_custom_command(TARGET fes_python POST_BUILD COMMAND ${CMAKE_COMMAND} -E copy_if_different
    ${PROJECT_SOURCE_DIR}/python/fes.pyi ${PROJECT_BINARY_DIR}/python/fes.pyi)
  # Where Debian's python3 looks: /usr/lib/python3/dist-packages for the
  # system prefix, PREFIX/lib/python3.X/dist-packages for /usr/local.
  if(CMAKE_INSTALL_PREFIX STREQUAL "/usr")
    set(FES_PYTHON_SITE_DEFAULT lib/python3/dist-packages)
  else()
    set(FES_PYTHON_SITE_DEFAULT
        lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/dist-packages)
  endif()
  set(FES_PYTHON_SITE ${FES_PYTHON_SITE_DEFAULT} CACHE STRING "module directory under the prefix")
  install(TARGETS fes_python LIBRARY DESTINATION ${FES_PYTHON_SITE} COMPONENT python)
  install(FILES python/fes.pyi DESTINATION ${FES_PYTHON_SITE} COMPONENT python)
  if(FES_BUILD_TESTS AND FES_BUILD_CLI)
    add_test(NAME python COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
             ${PROJECT_SOURCE_DIR}/tests/python)
    set_tests_properties(python PROPERTIES LABELS python ENVIRONMENT
      "PYTHONPATH=${PROJECT_BINARY_DIR}/python;MPLBACKEND=Agg;OMP_WAIT_POLICY=PASSIVE;FES=$<TARGET_FILE:fes_cli>;REFSIM=$<TARGET_FILE:fes_refsim>;SRCDIR=${PROJECT_SOURCE_DIR};BUILDDIR=${PROJECT_BINARY_DIR}")
  endif()
elseif(FES_PYTHON)
  message(STATUS "fes: no Python module (python3-dev and python3-numpy for ${FES_PYTHON_EXECUTABLE} not found)")
endif()
