"""Close the loop on the simulated two-HASEL arm through self-sensing (seed Fig. 7d steps).

Run: ``python examples/closed_loop.py``  (a few seconds; writes closed_loop.png)
"""

from selfsense.control import ClosedLoop, LoopConfig, steps
from selfsense.control.experiment import Fig7dResult, plot_fig7d, step_metrics

loop = ClosedLoop(LoopConfig())  # 40 kHz ADC, 1 kHz sine, 90 Hz loop, the seed's gains
loop.calibrate(form="monotone")  # offline characterisation: Ca -> displacement
res = loop.run(lambda t: steps(t), duration=25.0)  # 4 -> 16 -> 24 -> 16 -> 4 mm
metrics, reasons = step_metrics(res)
for k, v in metrics.items():
    print(f"{k:32s} {v:8.2f}")
plot_fig7d(Fig7dResult(res, res, res, metrics), "closed_loop.png", title="steps")
