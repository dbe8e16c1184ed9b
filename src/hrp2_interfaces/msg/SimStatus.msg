# Health of the simulation bridge.
std_msgs/Header header
string scenario
bool running                            # false after divergence until /sim/reset
uint64 steps                            # physics steps since reset
uint64 lockstep_misses                  # ticks where no command arrived in time
uint64 rejected_commands                # NaN/inf, wrong length or unknown names
uint64 clamped_commands                 # targets outside joint limits, clamped
string message
