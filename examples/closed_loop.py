"""Close the loop on the simulated two-HASEL arm through self-sensing (seed Fig. 7d steps).

Run: ``python examples/closed_loop.py``  (a few seconds; writes closed_loop.png)
"""

from selfsense.control import ClosedLoop, LoopConfig, steps
from selfsense.control.experiment import STEP_HEADER, plot_run, step_rows, step_table

loop = ClosedLoop(LoopConfig())  # 40 kHz ADC, 1 kHz sine, 90 Hz loop, the seed's gains
loop.calibrate(form="monotone")  # offline characterisation: Ca -> displacement
res = loop.run(lambda t: steps(t), duration=25.0)  # 4 -> 16 -> 24 -> 16 -> 4 mm
print(" | ".join(STEP_HEADER))
for row in step_rows(step_table(res)):  # every step: rise, overshoot, settling, error
    print(" | ".join(row))
plot_run(res, "closed_loop.png", title="steps")
