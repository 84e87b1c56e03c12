# cmake -DLAB= -DDIR= -DTMP= -P report_current.cmake
# The committed report of an evaluation (DIR/report.md) is what `msvs-lab report` makes of its
# committed results (DIR/results.json), byte for byte: no number in it was edited by hand, and the
# report's generator has not changed since the results were written without the report following.
file(REMOVE_RECURSE ${TMP})
file(MAKE_DIRECTORY ${TMP})
if(NOT EXISTS ${DIR}/results.json OR NOT EXISTS ${DIR}/report.md)
  message(FATAL_ERROR "${DIR}: results.json or report.md missing")
endif()
file(COPY ${DIR}/results.json DESTINATION ${TMP})
execute_process(COMMAND ${LAB} report ${TMP} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "msvs-lab report ${TMP}: exit code ${rc}\n${out}${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${DIR}/report.md ${TMP}/report.md RESULT_VARIABLE diff)
if(NOT diff EQUAL 0)
  execute_process(COMMAND diff -u ${DIR}/report.md ${TMP}/report.md OUTPUT_VARIABLE d)
  message(FATAL_ERROR "${DIR}/report.md is not what its results.json gives (msvs-lab report ${DIR} regenerates it):\n${d}")
endif()
message("ok: ${DIR}/report.md regenerated from its results.json byte for byte")
