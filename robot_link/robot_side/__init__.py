"""The robot side's core: what every robot-side process (``hopper sim``, ``hopper xbee``,
``hopper replay``) owes the bus and the operator.

* ``lease.py``: the pilot lease and its books (pure; times passed in);
* ``supervisor.py``: command ages, the hold, clamps, the E-stop latch, modes and their Acks
  (pure);
* ``inbox.py``: the command subscribers (Zenoh callbacks queue bytes; the process's loop
  decodes and dispatches).
"""
