//! The one shared watertight ray–triangle test (being written).
