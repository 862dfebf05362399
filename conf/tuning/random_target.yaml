# @package _global_
# The same learner settings as the fixed target.
defaults:
  - fixed_target
