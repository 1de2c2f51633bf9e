# bench_run.py --real-time-params: the simulator's process on CPU 1, the CPU bench_run.py pins its busy
# loop to on a 2-core host (its last CPU); with more cores, put the last CPU's number here.
simulator:
  ros__parameters:
    cpu_affinity: [1]
