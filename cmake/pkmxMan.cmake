# Writes the man page pkmx.1 with help2man: the top-level `pkmx --help` and, in a SUBCOMMANDS
# section, each subcommand's --help as it prints it.
#   cmake -DPKMX=path/to/pkmx -DVERSION=0.1.0 -DHELP2MAN=help2man -DOUT=pkmx.1 -P pkmxMan.cmake
# The version is project(VERSION), not `pkmx --version`, which names the build machine's SIMD target.
# The program runs as plain `pkmx` (PATH), so that no build path appears in its usage lines.
get_filename_component(dir "${PKMX}" DIRECTORY)
set(path "${dir}:$ENV{PATH}")
execute_process(COMMAND ${CMAKE_COMMAND} -E env "PATH=${path}" pkmx --help
                OUTPUT_VARIABLE top RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "pkmx --help failed (${rc})")
endif()
# The subcommands: the indented names after "Subcommands:".
string(REGEX REPLACE ".*\nSubcommands:\n" "" listing "${top}")
string(REGEX REPLACE "\n\n.*" "" listing "${listing}")
string(REGEX MATCHALL "(^|\n)  [a-z]+" names "${listing}")
set(include "[SUBCOMMANDS]\nEach subcommand's options, as `pkmx SUBCOMMAND --help` prints them.\n")
foreach(name IN LISTS names)
  string(STRIP "${name}" name)
  execute_process(COMMAND ${CMAKE_COMMAND} -E env "PATH=${path}" pkmx ${name} --help
                  OUTPUT_VARIABLE help RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "pkmx ${name} --help failed (${rc})")
  endif()
  # roff: backslashes escaped, no line may start with a control character.
  string(REPLACE "\\" "\\e" help "${help}")
  string(REGEX REPLACE "(^|\n)([.'])" "\\1\\\\&\\2" help "${help}")
  string(APPEND include ".SS ${name}\n.nf\n${help}.fi\n")
endforeach()
string(APPEND include "[SEE ALSO]\npkmx-report OUT.h5 -o DIR writes the HTML report of an output file;\n"
       "the installed share/pkmx/jobs hold the paper's study; share/doc/pkmx has the library and Python guides.\n")
get_filename_component(outdir "${OUT}" DIRECTORY)
file(MAKE_DIRECTORY "${outdir}")
file(WRITE "${OUT}.h2m" "${include}")
execute_process(COMMAND ${CMAKE_COMMAND} -E env "PATH=${path}" ${HELP2MAN} --no-info --section=1 "--version-string=${VERSION}"
                        "--name=design-space explorer for planar parallel manipulators" --include=${OUT}.h2m
                        --output=${OUT} pkmx
                RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "help2man failed (${rc})")
endif()
