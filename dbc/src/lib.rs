//! The DBC codec of the fault-monitoring daemon: `turbine.dbc` is the one description of every
//! frame. Empty until the CAN-daemon issue lands.
