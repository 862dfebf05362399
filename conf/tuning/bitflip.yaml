# @package _global_
# The paper's choice for the bit flip (Sec. II-C), applied after algo so that command-line
# overrides still win: BER samples R_b with P_{t,b} = 1 until epoch 1,000, then 0
# (the step schedule's defaults; algo.ber.schedule.p0 / .horizon change them).
algo:
  ber:
    schedule:
      name: step
