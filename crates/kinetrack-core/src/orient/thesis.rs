//! The thesis attitude filter (Nelson 2005, Chapter 4 and Appendix C.3).
