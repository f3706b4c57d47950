# Planning for an accuracy in the simulated cell: the predicted 1-sigma and cell time of the fixed
# recipe and of a chosen plan against what runs of them achieve. Takes about a minute a seed at
# speed-up 1: build/bench/plan_bench [--seeds 20] [--speedup 1].
handeye_add_bench(plan_bench SOURCES plan_bench.cpp LIBS handeye::service handeye::run handeye::sim_cell)
target_include_directories(plan_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(plan_bench PRIVATE HANDEYE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The run store's list over 5000 runs, cold and warm: build/bench/run_store_bench.
handeye_add_bench(run_store_bench SOURCES run_store_bench.cpp LIBS handeye::run benchmark::benchmark)

# runs.list and status over the control socket with 5000 runs in the state dir, the service on the
# simulated cell: build/bench/runs_list_bench [--runs 5000] [--seconds 10].
handeye_add_bench(runs_list_bench SOURCES runs_list_bench.cpp LIBS handeye::service handeye::run handeye::sim_cell)
target_include_directories(runs_list_bench PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(runs_list_bench PRIVATE HANDEYE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
