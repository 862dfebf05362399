# BER whose forward replay R_f is a HER buffer: relabelled forward and back-stepped transitions.
defaults:
  - /schema/algo@_here_
  - _self_

name: ber_her
replay:
  _target_: ber_torchrl.build_replays.ber
  relabel: true  # R_f relabelled by HER (algo.her)
her:
  ratio: 0.8
  strategy: future
