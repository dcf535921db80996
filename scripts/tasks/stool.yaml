# A stool, for scripts/ppo_algorithms.py: three legs in any order, then the seat; beside that
# block, a footrest gathered then attached. No object model: the learners observe task states.
name: stool
root:
  kind: parallel
  children:
    - kind: sequential
      children:
        - kind: parallel
          children:
            - {kind: leaf, name: leg 1}
            - {kind: leaf, name: leg 2}
            - {kind: leaf, name: leg 3}
        - {kind: leaf, name: attach seat}
    - kind: sequential
      children:
        - {kind: leaf, name: gather parts footrest}
        - {kind: leaf, name: attach footrest}
