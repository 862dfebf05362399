# The soft snake robot to random targets on the half ring d ∈ [0.3, 1] m, α ∈ [0, π], with the
# expanding-sectors curriculum over the training epochs, paper Sec. III-C-3.
defaults:
  - /schema/snake@_here_
  - _self_

name: random_target
