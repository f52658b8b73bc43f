# ctest example:quickstart:compiled-instantiates-nothing (cmake -P): the compiled-mode objects
# (OBJECTS) must not define what PpoLearner's out-of-line members call (PPO's update rule, the
# pipeline's prepare / gather, the critic update), which remarl::compiled holds; the header-only
# objects (HEADER_ONLY_OBJECTS) must (the control: the pattern matches what the compiler emits).
set(_pattern "(PpoUpdate<[^\n]*>::update\\(|PpoPipeline<[^\n]*>::(prepare|gather_epoch)\\(|ppo_critic_update<)")
function(_remarl_defined_members objects out)
  execute_process(COMMAND ${NM} -C --defined-only ${objects} OUTPUT_VARIABLE _syms RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "${NM} failed on ${objects}")
  endif()
  string(REGEX MATCHALL "[^\n]*${_pattern}[^\n]*" _hits "${_syms}")
  set(${out} "${_hits}" PARENT_SCOPE)
endfunction()
_remarl_defined_members("${OBJECTS}" _compiled)
_remarl_defined_members("${HEADER_ONLY_OBJECTS}" _header_only)
if(NOT _header_only)
  message(FATAL_ERROR "control failed: the header-only objects define no PPO update code; the check's pattern is stale")
endif()
if(_compiled)
  message(FATAL_ERROR "the compiled-mode objects instantiate PpoLearner's update code themselves "
                      "(the extern template declarations did not apply):\n${_compiled}")
endif()
message(STATUS "compiled mode: PPO update code in ${OBJECTS}; the header-only objects define ${_header_only}")
