//! The thesis 22-byte packet (Nelson 2005, Table 5.1).
