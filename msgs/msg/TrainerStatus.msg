# Progress of the trainer node: one message per bag it handled.

std_msgs/Header header      # stamp: wall-clock time of the update
uint32 policy_version       # version of the weights the trainer wrote last
uint64 updates              # updates done so far
uint64 decisions            # decisions learned from so far
uint32 bags_trained         # bags that gave an update
uint32 bags_skipped         # bags that gave nothing to learn from (stale version, no episode, damage)
string last_bag             # the bag handled last
float64 mean_return         # mean episode return R_global of that bag (reward units)
float64 success_rate        # share of that bag's episodes in which the AV arrived, in [0, 1]
float64 approx_kl           # the update's approximate KL divergence (nats; NaN if none)
