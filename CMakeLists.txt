cmake_minimum_required(VERSION 3.18)

# C is enabled because Debian's ITK config runs FindHDF5, which needs it.
project(ctdic
  VERSION 0.1.0
  DESCRIPTION "X-ray CT direct shear toolkit: volume I/O, DVC, strain, DEM"
  LANGUAGES C CXX)

option(CTDIC_BUILD_TESTS "Build the GoogleTest suite (run by CTest)" ON)
option(CTDIC_BUILD_BENCH "Build the Google Benchmark programs in tests/bench" ON)
option(CTDIC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CTDIC_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(CTDIC_NATIVE "Optimise for the building machine (-march=native)" OFF)
set(CTDIC_MPI AUTO CACHE STRING "Deal independent runs over MPI ranks: AUTO (where Open MPI is installed), ON, OFF")
set_property(CACHE CTDIC_MPI PROPERTY STRINGS AUTO ON OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(TIFF REQUIRED)
find_package(ZLIB REQUIRED)

if(CTDIC_FUZZ)
  # A fuzz build holds only the libFuzzer targets: they are built with clang, and Debian's ITK
  # headers accept only GCC, so the ITK-based parts of libdic are left out of it.
  add_library(ctdic_build_flags INTERFACE)
  target_compile_features(ctdic_build_flags INTERFACE cxx_std_17)
  target_compile_options(ctdic_build_flags INTERFACE -Wall -Wextra -fno-omit-frame-pointer
    -fsanitize=fuzzer-no-link,address,undefined)
  target_link_options(ctdic_build_flags INTERFACE -fsanitize=address,undefined)
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3F REQUIRED IMPORTED_TARGET fftw3f)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc)
find_package(ITK REQUIRED COMPONENTS ITKCommon ITKIOImageBase ITKIOMeta ITKIONRRD ITKIONIFTI)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(tomlplusplus 3 REQUIRED)
if(CTDIC_MPI STREQUAL "ON")
  find_package(MPI REQUIRED COMPONENTS C)
elseif(CTDIC_MPI STREQUAL "AUTO")
  find_package(MPI QUIET COMPONENTS C)
endif()
if(MPI_C_FOUND)
  message(STATUS "ct-dic: with MPI ${MPI_C_VERSION} (${MPIEXEC_EXECUTABLE})")
else()
  message(STATUS "ct-dic: without MPI (install libopenmpi-dev to deal runs over ranks)")
endif()

# Compile options shared by every target of the project.
add_library(ctdic_build_flags INTERFACE)
target_compile_features(ctdic_build_flags INTERFACE cxx_std_17)
target_compile_options(ctdic_build_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
)
if(CTDIC_NATIVE)
  target_compile_options(ctdic_build_flags INTERFACE -march=native)
endif()
if(CTDIC_SANITIZE)
  target_compile_options(ctdic_build_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  target_link_options(ctdic_build_flags INTERFACE -fsanitize=address,undefined)
endif()

include(GNUInstallDirs)

# A library of the project: C++17 for whoever uses it; the project's warning (and sanitizer) flags for
# itself only, never for a program built against the installed package.
function(ctdic_library target export_name)
  add_library(ctdic::${export_name} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
  target_compile_features(${target} PUBLIC cxx_std_17)
  target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:ctdic_build_flags>)
endfunction()

add_subdirectory(libdic)
add_subdirectory(libdem)
add_subdirectory(tools)

# cmake --install build --prefix P: the command, the libraries, their public headers, and a CMake
# package (find_package(ctdic) gives ctdic::dic, ctdic::dem, ctdic::phantom, ctdic::measure and
# ctdic::explain).
include(CMakePackageConfigHelpers)
install(TARGETS ct-dic RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS ctdic_dic ctdic_dem ctdic_phantom ctdic_measure ctdic_explain EXPORT ctdicTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY libdic/include/ libdem/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(ctdic_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/ctdic)
install(EXPORT ctdicTargets NAMESPACE ctdic:: DESTINATION ${ctdic_cmake_dir})
configure_package_config_file(cmake/ctdicConfig.cmake.in ${PROJECT_BINARY_DIR}/ctdicConfig.cmake
  INSTALL_DESTINATION ${ctdic_cmake_dir})
# 0.x: a minor version may change the API.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/ctdicConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/ctdicConfig.cmake ${PROJECT_BINARY_DIR}/ctdicConfigVersion.cmake
  DESTINATION ${ctdic_cmake_dir})
install(FILES README.md CHANGELOG.md LICENSE CITATION.cff DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs FILES_MATCHING PATTERN "*.md")

if(CTDIC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
