//! `capflow bench --backend gpu` (to be written).
