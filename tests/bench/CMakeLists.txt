# The hot loops compiled to vector code (bench/check_vector_code.py): on an AVX-512 build, the
# kick/drift pass, the force loop's contact law and the contact test must use zmm registers, a
# fallback to scalar code (which no physics test sees) fails here. Other builds: skipped (77).
# Reads dem-bench's disassembly (objdump), runs nothing: about a second.
add_test(NAME hot_loops_are_vector_code
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/bench/check_vector_code.py $<TARGET_FILE:dem-bench>)
set_tests_properties(hot_loops_are_vector_code PROPERTIES LABELS unit TIMEOUT 60 SKIP_RETURN_CODE 77)
