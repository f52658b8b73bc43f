# remarl-train: the experiment harness. Every plug-in source (an algorithm x env family pair
# registering itself, e.g. ppo_smax_plugin.cpp) is picked up by the glob below.
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# Plug-ins named *_mujoco_plugin.cpp need the optional MuJoCo component. The other plug-ins
# compile in an object library whose flags depend on neither MuJoCo nor MPI, so that the test
# command's third stage (reconfigured without both) rebuilds only main.cpp and the MuJoCo part
# (docs/architecture.md#build-time); each plug-in registers itself from a static initialiser,
# and an object library's objects are linked as they are, so none is dropped.
file(GLOB _train_plugins CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_plugin.cpp)
set(_train_mujoco_plugins ${_train_plugins})
list(FILTER _train_mujoco_plugins INCLUDE REGEX "_mujoco_plugin\\.cpp$")
list(FILTER _train_plugins EXCLUDE REGEX "_mujoco_plugin\\.cpp$")
if(NOT REMARL_HAVE_MUJOCO)
  set(_train_mujoco_plugins "")
endif()
set(_train_libs remarl::remarl remarl_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
# GCC 12 reports false "may be used uninitialized" warnings inside its own AVX-512 intrinsics
# (avx512fintrin.h) when Eigen kernels of the nn layer are inlined here under -march=native.
set(_train_options "")
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(_train_options -Wno-maybe-uninitialized)
endif()
add_executable(remarl-train main.cpp)
target_link_libraries(remarl-train PRIVATE ${_train_libs})
target_compile_options(remarl-train PRIVATE ${_train_options})
if(_train_plugins)
  add_library(remarl_train_plugins OBJECT ${_train_plugins})
  target_link_libraries(remarl_train_plugins PRIVATE ${_train_libs})
  target_compile_options(remarl_train_plugins PRIVATE ${_train_options})
  target_sources(remarl-train PRIVATE $<TARGET_OBJECTS:remarl_train_plugins>)
endif()
if(_train_mujoco_plugins)
  add_library(remarl_train_mujoco_plugins OBJECT ${_train_mujoco_plugins})
  target_link_libraries(remarl_train_mujoco_plugins PRIVATE ${_train_libs} remarl::mujoco)
  target_compile_options(remarl_train_mujoco_plugins PRIVATE ${_train_options})
  target_sources(remarl-train PRIVATE $<TARGET_OBJECTS:remarl_train_mujoco_plugins>)
  target_link_libraries(remarl-train PRIVATE remarl::mujoco)
endif()
list(APPEND _train_plugins ${_train_mujoco_plugins})
if(REMARL_HAVE_MPI)
  target_link_libraries(remarl-train PRIVATE remarl::mpi)
endif()
install(TARGETS remarl-train)

# End-to-end kill -9 and resume check of the real binary (only when a plug-in is built).
if(REMARL_BUILD_TESTS AND _train_plugins AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh)
  add_test(NAME train:kill_resume_binary
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
            ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs)
  set_tests_properties(train:kill_resume_binary PROPERTIES LABELS unit TIMEOUT 300)
  # The same with MAPPO's ValueNorm, whose running statistics must travel in the checkpoint.
  add_test(NAME train:kill_resume_binary_value_norm
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
            ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs_value_norm --value-norm true)
  set_tests_properties(train:kill_resume_binary_value_norm PROPERTIES LABELS unit TIMEOUT 300)
  # HAPPO (per-agent Adams, the agent-order RNG) and POLA (per-agent Adams) on smax:3m.
  foreach(_algo happo pola)
    add_test(NAME train:kill_resume_binary_${_algo}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
              ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs_${_algo})
    set_tests_properties(train:kill_resume_binary_${_algo} PROPERTIES LABELS unit TIMEOUT 300
      ENVIRONMENT "KILL_RESUME_ARGS=--algo ${_algo} --env smax:3m --steps 6e4 --num-envs 8 --rollout-length 64 --eval-every 2.5e3 --eval-episodes 8 --checkpoint-every 4 --hidden 32;KILL_RESUME_RUN=smax-3m/${_algo}/seed-0")
  endforeach()
  # Recurrent ReMAPPO (--recurrent true, K = 2) on smax:3m: the GRU actor, its Adam, and sequence
  # minibatches of 16 steps; the runner's hidden state restarts with the env at each segment.
  add_test(NAME train:kill_resume_binary_recurrent
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
            ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs_recurrent)
  set_tests_properties(train:kill_resume_binary_recurrent PROPERTIES LABELS unit TIMEOUT 300
    ENVIRONMENT "KILL_RESUME_ARGS=--algo remappo --k 2 --recurrent true --gru-hidden 16 --sequence-length 16 --env smax:3m --steps 6e4 --num-envs 8 --rollout-length 64 --eval-every 2.5e3 --eval-episodes 8 --checkpoint-every 4 --hidden 32;KILL_RESUME_RUN=smax-3m/remappo-rnn/seed-0")
  # QMIX on smax:3m: learner (θ, θ⁻, Adam, counters), runner RNGs and the episode buffer resume.
  add_test(NAME train:kill_resume_binary_qmix
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
            ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs_qmix --checkpoint-buffer true)
  set_tests_properties(train:kill_resume_binary_qmix PROPERTIES LABELS unit TIMEOUT 300
    ENVIRONMENT "KILL_RESUME_ARGS=--algo qmix --env smax:3m --steps 3e4 --num-envs 4 --rollout-length 32 --hidden 32 --mixer-embed 8 --mixer-hidden 16 --buffer-episodes 60 --batch-episodes 4 --epochs 2 --ql-learning-starts 1000 --epsilon-decay-fraction 0.2 --target-update-interval 2 --eval-every 1500 --eval-episodes 4 --checkpoint-every 4;KILL_RESUME_RUN=smax-3m/qmix/seed-0")
  # Recurrent ReFACMAC and ReMADDPG (--recurrent true, K = 2) on smax:3m: GRU actor, critic, both
  # Adams, hard targets, the runner's RNGs and the episode buffer resume.
  foreach(_algo refacmac remaddpg)
    add_test(NAME train:kill_resume_binary_${_algo}_rnn
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
              ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs_${_algo}_rnn --checkpoint-buffer true)
    set_tests_properties(train:kill_resume_binary_${_algo}_rnn PROPERTIES LABELS unit TIMEOUT 300
      ENVIRONMENT "KILL_RESUME_ARGS=--algo ${_algo} --k 2 --recurrent true --env smax:3m --steps 2e4 --num-envs 4 --rollout-length 32 --gru-hidden 16 --critic-hidden 16,16 --mixer-embed 8 --buffer-episodes 60 --batch-episodes 4 --epochs 2 --learning-starts 500 --epsilon-anneal-steps 5000 --target-update-interval 3 --eval-every 1000 --eval-episodes 4 --checkpoint-every 4;KILL_RESUME_RUN=smax-3m/${_algo}-rnn/seed-0")
  endforeach()
  # ReFACMAC on multi-agent MuJoCo: learner, targets, runner RNGs and the replay buffer resume.
  if(REMARL_HAVE_MUJOCO)
    add_test(NAME train:kill_resume_binary_refacmac
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kill_resume_test.sh $<TARGET_FILE:remarl-train>
              ${CMAKE_CURRENT_BINARY_DIR}/kill_resume_runs_refacmac --checkpoint-buffer true)
    set_tests_properties(train:kill_resume_binary_refacmac PROPERTIES LABELS unit TIMEOUT 300
      ENVIRONMENT "KILL_RESUME_ARGS=--algo refacmac --k 2 --env mujoco:HalfCheetah-2x3 --steps 8000 --num-envs 1 --actor-hidden 32,32 --critic-hidden 32,32 --batch-size 32 --start-steps 500 --learning-starts 300 --collect-steps 250 --eval-every 1000 --eval-episodes 2 --checkpoint-every 4;KILL_RESUME_RUN=mujoco-HalfCheetah-2x3/refacmac/seed-0")
  endif()
endif()

# `tools/plot.py runs` on synthetic run directories (Debian's python3, which has matplotlib).
find_program(REMARL_PLOT_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT REMARL_PLOT_PYTHON)
  find_program(REMARL_PLOT_PYTHON python3)
endif()
if(REMARL_BUILD_TESTS AND REMARL_PLOT_PYTHON AND _train_plugins)
  # Unwritable --out, corrupt latest checkpoint (--resume-previous), --play / --record.
  add_test(NAME train:cli_binary
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:remarl-train> ${CMAKE_CURRENT_BINARY_DIR}/cli_runs
            ${PROJECT_SOURCE_DIR}/tools/render_smax.py ${REMARL_PLOT_PYTHON})
  set_tests_properties(train:cli_binary PROPERTIES LABELS unit TIMEOUT 300)
  # Untrusted input (issue 32): hostile checkpoints with valid checksums, a FIFO, the fallback to
  # previous.ckpt, SIGINT/SIGTERM, EFBIG, the run lock, refused configurations, CLI errors.
  add_test(NAME train:untrusted_input_binary
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/untrusted_input_test.sh $<TARGET_FILE:remarl-train>
            ${CMAKE_CURRENT_BINARY_DIR}/untrusted_input_runs ${REMARL_PLOT_PYTHON})
  set_tests_properties(train:untrusted_input_binary PROPERTIES LABELS unit TIMEOUT 300)
  if(REMARL_HAVE_MUJOCO)
    # FACMAC on mujoco:HalfCheetah-2x3: train, --play --episodes, --record a MuJoCo replay.
    add_test(NAME train:offpolicy_play_binary
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/offpolicy_play_test.sh $<TARGET_FILE:remarl-train>
              ${CMAKE_CURRENT_BINARY_DIR}/offpolicy_play_runs ${REMARL_PLOT_PYTHON})
    set_tests_properties(train:offpolicy_play_binary PROPERTIES LABELS unit TIMEOUT 300)
  endif()
endif()
if(REMARL_BUILD_TESTS AND REMARL_PLOT_PYTHON)
  add_test(NAME train:plot_runs
    COMMAND ${REMARL_PLOT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/plot_runs_test.py ${PROJECT_SOURCE_DIR}/tools/plot.py
            ${CMAKE_CURRENT_BINARY_DIR}/plot_runs_scratch)
  set_tests_properties(train:plot_runs PROPERTIES LABELS unit TIMEOUT 120)
  # tools/study.py (docs/results.md): t quantiles, Welch and bootstrap intervals, report.
  add_test(NAME train:study_report
    COMMAND ${REMARL_PLOT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/study_report_test.py ${PROJECT_SOURCE_DIR}/tools/study.py
            ${CMAKE_CURRENT_BINARY_DIR}/study_report_scratch)
  set_tests_properties(train:study_report PROPERTIES LABELS unit TIMEOUT 120)
  # tools/protocol.py and study.py aggregate / export (IQM, probability of improvement, profiles,
  # optimality gap, stratified bootstrap; marl-eval's JSON): hand-computed small tables. Needs numpy.
  add_test(NAME train:study_protocol
    COMMAND ${REMARL_PLOT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/study_protocol_test.py ${PROJECT_SOURCE_DIR}/tools/study.py
            ${CMAKE_CURRENT_BINARY_DIR}/study_protocol_scratch)
  set_tests_properties(train:study_protocol PROPERTIES LABELS unit TIMEOUT 120)
  # scripts/study.sh with a stand-in remarl-train: states, fresh / --resume / skip, PID file.
  add_test(NAME train:study_sh
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/study_sh_test.sh ${PROJECT_SOURCE_DIR}/scripts/study.sh
            ${CMAKE_CURRENT_BINARY_DIR}/study_sh_scratch)
  set_tests_properties(train:study_sh PROPERTIES LABELS unit TIMEOUT 120)
endif()

# remarl-train under mpirun (label mpi; only with the optional MPI part): data-parallel runs
# bit-identical to one process, seed sweeps over ranks, a killed rank and --resume. Open MPI
# refuses to run as root unless told: the two variables are set for these tests only.
if(REMARL_BUILD_TESTS AND REMARL_HAVE_MPI AND _train_plugins)
  set(_mpi_env "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1")
  # One case per entry: NAME|MODE|ARGS... (mpi_test.sh's modes).
  set(_mpi_cases "identity_mappo|identity|mappo|1" "identity_remappo_k2|identity|remappo|2" "sweep|sweep"
                 "kill_resume|kill" "resume_on_two_ranks|ranks_change" "identity_maddpg_smax|offpolicy|maddpg|1|smax:3m"
                 "identity_refacmac_k2_smax|offpolicy|refacmac|2|smax:3m" "identity_qmix_smax|valuebased|qmix"
                 "identity_vdn_smax|valuebased|vdn" "resume_qmix_on_two_ranks|valuebased_resume|qmix")
  if(REMARL_HAVE_MUJOCO)
    list(APPEND _mpi_cases "identity_refacmac_k2_mujoco|offpolicy|refacmac|2|mujoco:HalfCheetah-2x3")
  endif()
  foreach(_entry IN LISTS _mpi_cases)
    string(REPLACE "|" ";" _case "${_entry}")
    list(GET _case 0 _name)
    list(GET _case 1 _mode)
    set(_extra "")
    list(LENGTH _case _n)
    if(_n GREATER 2)
      list(SUBLIST _case 2 -1 _extra)
    endif()
    add_test(NAME mpi:${_name}
      COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mpi_test.sh ${_mode} $<TARGET_FILE:remarl-train>
              ${CMAKE_CURRENT_BINARY_DIR}/mpi_runs_${_name} ${REMARL_MPIEXEC} ${_extra})
    set_tests_properties(mpi:${_name} PROPERTIES LABELS mpi TIMEOUT 300 ENVIRONMENT "${_mpi_env}")
  endforeach()
endif()
