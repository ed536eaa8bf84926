# Builds the CartPendulum FMU's shared library for one FMI version.
#
# cosim/plant_fmu/build.py drives this: it generates config.h (value references, start
# values, GUID) from fmu/variables.toml into CONFIG_DIR, configures with
#   -DFMI_VERSION=2|3 -DFMI_HEADERS_DIR=<fmpy>/c-code -DCONFIG_DIR=<generated dir>
# builds the target CartPendulum, and packages the .fmu. The library's only
# exported symbols are the fmi2* / fmi3* API functions (hidden visibility).
cmake_minimum_required(VERSION 3.16)
project(CartPendulum LANGUAGES C)

set(FMI_VERSION "2" CACHE STRING "FMI version to build: 2 or 3")
set(FMI_HEADERS_DIR "" CACHE PATH "Directory holding fmi2Functions.h / fmi3Functions.h")
set(CONFIG_DIR "" CACHE PATH "Directory holding the generated config.h")

if(NOT FMI_VERSION STREQUAL "2" AND NOT FMI_VERSION STREQUAL "3")
  message(FATAL_ERROR "FMI_VERSION must be 2 or 3, got '${FMI_VERSION}'")
endif()
foreach(header_dir FMI_HEADERS_DIR CONFIG_DIR)
  if(NOT IS_DIRECTORY "${${header_dir}}")
    message(FATAL_ERROR "${header_dir} = '${${header_dir}}' is not a directory")
  endif()
endforeach()
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi${FMI_VERSION}Functions.h")
  message(FATAL_ERROR "${FMI_HEADERS_DIR} holds no fmi${FMI_VERSION}Functions.h")
endif()
if(NOT EXISTS "${CONFIG_DIR}/config.h")
  message(FATAL_ERROR "${CONFIG_DIR} holds no config.h")
endif()

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(MODEL_SOURCES
  src/model.c
  src/dopri5.c
  src/stepper.c
  src/instance.c
  src/fmi${FMI_VERSION}Functions.c
)

add_library(CartPendulum SHARED ${MODEL_SOURCES})
set_target_properties(CartPendulum PROPERTIES
  PREFIX ""
  C_STANDARD 11
  C_STANDARD_REQUIRED ON
  C_EXTENSIONS OFF
  C_VISIBILITY_PRESET hidden
)
target_include_directories(CartPendulum PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/src" "${CONFIG_DIR}")
# The FMI headers are third-party: their warnings are not ours.
target_include_directories(CartPendulum SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
target_compile_definitions(CartPendulum PRIVATE FMI_VERSION=${FMI_VERSION})
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(CartPendulum PRIVATE -Wall -Wextra -Werror -Wshadow -Wconversion
                         -Wno-sign-conversion -Wstrict-overflow=2 -Wformat=2 -Wno-format-nonliteral)
elseif(MSVC)
  target_compile_options(CartPendulum PRIVATE /W4 /WX)
endif()
find_library(MATH_LIBRARY m)
if(MATH_LIBRARY)
  target_link_libraries(CartPendulum PRIVATE ${MATH_LIBRARY})
endif()
