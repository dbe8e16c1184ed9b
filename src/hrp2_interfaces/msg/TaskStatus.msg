# Progress of a step-over or pivot task.
uint8 PENDING=0
uint8 RUNNING=1
uint8 SUCCEEDED=2
uint8 FAILED=3
uint8 CANCELED=4

std_msgs/Header header
string task_id
string task                       # "stepover" | "pivot"
uint8 state                       # one of the constants above
string phase                      # e.g. "approach", "phase1_front_foot", "incline"
float64 progress                  # [0..1]
string message
