# The finger with its fingertip held on a horizontal plane (the thesis's 2-D "tablet" task).
defaults:
  - finger
variant: tablet
