# Any TorchRL env that meets the contract (docs/own_env.md), named on the command line:
#   python train.py algo=ber task=plugin +task.env._target_=mypkg.MyEnv task.action_space=continuous
# Its arguments go beside it (+task.env.size=2); a yaml of your own in conf/task/ does the same.
defaults:
  - /schema/task@_here_
  - _self_

name: plugin
