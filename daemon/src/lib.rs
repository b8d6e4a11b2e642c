//! The fault-monitoring daemon `fdid`: bus I/O, tick assembly, the estimation step, alarms and
//! MCAP logging. Empty until the CAN-daemon issue lands.
