//! The sandboxed engine: the limits, no `eval`, imports only from the mission's own folder,
//! and the operation budget between vehicle calls.

use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

use rhai::module_resolvers::FileModuleResolver;
use rhai::{Dynamic, Engine, EvalAltResult, Module, ModuleResolver, Position};

type SharedModule = Arc<Module>;

use crate::budget::Budget;
use crate::limits::Limits;

/// Resolves `import "name"` to `name.rhai` in the mission's folder, and nowhere else.
struct FolderResolver {
    files: Option<FileModuleResolver>,
}

impl FolderResolver {
    fn new(folder: Option<&Path>) -> Self {
        Self {
            files: folder.map(|f| {
                let mut files = FileModuleResolver::new_with_path(f);
                files.enable_cache(true);
                files
            }),
        }
    }
}

impl ModuleResolver for FolderResolver {
    fn resolve(
        &self,
        engine: &Engine,
        _source: Option<&str>,
        path: &str,
        pos: Position,
    ) -> Result<SharedModule, Box<EvalAltResult>> {
        let inside = !path.is_empty()
            && Path::new(path)
                .components()
                .all(|c| matches!(c, Component::Normal(_)));
        // A refusal is a runtime error, not `ErrorModuleNotFound`: the engine replaces that
        // one's message with the bare path, and the reason would be lost.
        if !inside {
            return Err(EvalAltResult::ErrorRuntime(
                format!(
                    "import \"{path}\": a mission imports only from its own folder (a name \
                     such as \"paths\", without `..` or a leading `/`)"
                )
                .into(),
                pos,
            )
            .into());
        }
        match &self.files {
            // Resolved against the folder, never against the importing file's own place.
            Some(files) => files.resolve(engine, None, path, pos),
            None => Err(EvalAltResult::ErrorRuntime(
                format!("import \"{path}\": a built-in mission has no folder to import from")
                    .into(),
                pos,
            )
            .into()),
        }
    }
}

/// A sandboxed engine for a mission in `folder` (`None`: built in).
pub fn engine(limits: &Limits, folder: Option<&Path>, budget: Arc<Budget>) -> Engine {
    let mut engine = Engine::new();
    engine
        .set_max_call_levels(limits.call_depth)
        .set_max_expr_depths(limits.expr_depth, limits.expr_depth)
        .set_max_string_size(limits.string_len)
        .set_max_array_size(limits.array_len)
        .set_max_map_size(limits.map_len)
        .set_max_modules(32)
        .set_module_resolver(FolderResolver::new(folder));
    engine.disable_symbol("eval");
    let limit = limits.operations;
    // Called once per operation; the budget counts the calls (see `Budget`).
    engine.on_progress(move |_total| {
        budget
            .progress(limit)
            .then(|| Dynamic::from("the operation limit"))
    });
    engine
}

/// The folder a mission file imports from.
pub fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}
