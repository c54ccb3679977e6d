//! The sandbox's limits. A mission is a script from a file a person wrote: it gets no file,
//! network or clock access (the engine has none), no `eval`, imports only from its own folder,
//! and these bounds on what it may compute. The autopilot sets them from its `MIS_*`
//! parameters.

/// What a mission may compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Operations between two calls that wait on the vehicle (`MIS_OPS`). Script code runs
    /// while vehicle time stands still, so this bounds how long a mission may compute in one
    /// instant; an endless loop without a `wait` stops here.
    pub operations: u64,
    /// Nested function calls (`MIS_CALL_DEPTH`).
    pub call_depth: usize,
    /// Nested expressions, at the top level and in functions (`MIS_EXPR_DEPTH`).
    pub expr_depth: usize,
    /// Characters in a string (`MIS_STR_LEN`).
    pub string_len: usize,
    /// Items in an array (`MIS_ARRAY_LEN`).
    pub array_len: usize,
    /// Entries in a map (`MIS_MAP_LEN`).
    pub map_len: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            operations: 1_000_000,
            call_depth: 32,
            expr_depth: 64,
            string_len: 4096,
            array_len: 10_000,
            map_len: 1000,
        }
    }
}
