# Builds the controller FMU's shared library for one FMI version.
#
# cosim/export/controller_c.py drives this: it generates cfmu_config.h (value references,
# sizes, the controller kind's functions, t0, h, GUID) and cfmu_design.c (the designed
# numbers) into CONFIG_DIR, configures with
#   -DFMI_VERSION=2|3 -DFMI_HEADERS_DIR=<fmpy>/c-code -DCONFIG_DIR=<generated dir>
#   -DCCORE_DIR=<controller/csrc>
# builds the target Controller, and packages the .fmu. The library's only exported
# symbols are the fmi2* / fmi3* API functions (hidden visibility; the controller core's
# CC_API is defined empty here), and it links nothing but the C library and libm.
cmake_minimum_required(VERSION 3.16)
project(Controller LANGUAGES C)

set(FMI_VERSION "2" CACHE STRING "FMI version to build: 2 or 3")
set(FMI_HEADERS_DIR "" CACHE PATH "Directory holding fmi2Functions.h / fmi3Functions.h")
set(CONFIG_DIR "" CACHE PATH "Directory holding the generated cfmu_config.h and cfmu_design.c")
set(CCORE_DIR "" CACHE PATH "Directory holding the controller's C core (controller/csrc)")

if(NOT FMI_VERSION STREQUAL "2" AND NOT FMI_VERSION STREQUAL "3")
  message(FATAL_ERROR "FMI_VERSION must be 2 or 3, got '${FMI_VERSION}'")
endif()
foreach(header_dir FMI_HEADERS_DIR CONFIG_DIR CCORE_DIR)
  if(NOT IS_DIRECTORY "${${header_dir}}")
    message(FATAL_ERROR "${header_dir} = '${${header_dir}}' is not a directory")
  endif()
endforeach()
if(NOT EXISTS "${FMI_HEADERS_DIR}/fmi${FMI_VERSION}Functions.h")
  message(FATAL_ERROR "${FMI_HEADERS_DIR} holds no fmi${FMI_VERSION}Functions.h")
endif()
foreach(generated cfmu_config.h cfmu_design.c)
  if(NOT EXISTS "${CONFIG_DIR}/${generated}")
    message(FATAL_ERROR "${CONFIG_DIR} holds no ${generated}")
  endif()
endforeach()

if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

add_library(Controller SHARED
  ${CCORE_DIR}/ccore_blocks.c
  ${CCORE_DIR}/ccore_proposed.c
  ${CCORE_DIR}/ccore_baselines.c
  ${CCORE_DIR}/ccore_reference.c
  ${CONFIG_DIR}/cfmu_design.c
  src/cfmu.c
  src/fmi${FMI_VERSION}Functions.c
)
set_target_properties(Controller PROPERTIES
  PREFIX ""
  C_STANDARD 99
  C_STANDARD_REQUIRED ON
  C_EXTENSIONS OFF
  C_VISIBILITY_PRESET hidden
)
target_include_directories(Controller PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/src" "${CONFIG_DIR}" "${CCORE_DIR}")
# The FMI headers are third-party: their warnings are not ours.
target_include_directories(Controller SYSTEM PRIVATE "${FMI_HEADERS_DIR}")
# CC_API empty: the controller core's functions are not exported from the FMU.
target_compile_definitions(Controller PRIVATE FMI_VERSION=${FMI_VERSION} CC_API=)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  # -ffp-contract=off: products and sums round as written, as in the controller core cosim
  # loads (controller/native_build.py), so the FMU's u is that core's u to the bit.
  target_compile_options(Controller PRIVATE -Wall -Wextra -Wpedantic -Werror -Wshadow -Wconversion
                         -Wno-sign-conversion -Wformat=2 -Wno-format-nonliteral -ffp-contract=off -fno-fast-math)
elseif(MSVC)
  target_compile_options(Controller PRIVATE /W4 /WX /fp:precise)
endif()
find_library(MATH_LIBRARY m)
if(MATH_LIBRARY)
  target_link_libraries(Controller PRIVATE ${MATH_LIBRARY})
endif()
