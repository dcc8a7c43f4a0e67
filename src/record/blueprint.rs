//! The viewer layout (blueprint), built from Rerun's blueprint archetypes with ids derived from the
//! view names, so the same layout always gives the same bytes (the SDK's builder draws random UUIDs).

use std::hash::{Hash, Hasher};

use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, ViewBlueprint, ViewContents, ViewportBlueprint,
};
use rerun::external::re_sdk_types::blueprint::components::{
    AutoLayout, AutoViews, ColumnShare, ContainerKind, IncludedContent, QueryExpression,
    RootContainer, RowShare, ViewClass,
};
use rerun::external::re_sdk_types::components::Name;
use rerun::external::re_sdk_types::datatypes::{Bool, Float32, Uuid};
use rerun::{AsComponents, EntityPath};

/// The kinds of view kestrel lays out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewKind {
    Spatial3D,
    Spatial2D,
    TimeSeries,
    TextLog,
    Graph,
    TextDocument,
}

impl ViewKind {
    fn class(self) -> &'static str {
        match self {
            ViewKind::Spatial3D => "3D",
            ViewKind::Spatial2D => "2D",
            ViewKind::TimeSeries => "TimeSeries",
            ViewKind::TextLog => "TextLog",
            ViewKind::Graph => "Graph",
            ViewKind::TextDocument => "TextDocument",
        }
    }
}

/// A node of the layout: a view, or a container of further nodes.
#[derive(Debug, Clone)]
pub enum Layout {
    View {
        kind: ViewKind,
        name: String,
        origin: String,
        /// Entity queries, e.g. `+ /world/**`.
        contents: Vec<String>,
    },
    Container {
        kind: ContainerKind,
        name: String,
        children: Vec<Layout>,
        /// Relative sizes of the children (columns of a horizontal, rows of a vertical container).
        shares: Option<Vec<f32>>,
    },
}

impl Layout {
    pub fn view(kind: ViewKind, name: &str, origin: &str) -> Self {
        Layout::View {
            kind,
            name: name.to_string(),
            origin: origin.to_string(),
            contents: vec!["$origin/**".to_string()],
        }
    }

    pub fn horizontal(name: &str, children: Vec<Layout>, shares: Option<Vec<f32>>) -> Self {
        Layout::Container {
            kind: ContainerKind::Horizontal,
            name: name.to_string(),
            children,
            shares,
        }
    }

    pub fn vertical(name: &str, children: Vec<Layout>, shares: Option<Vec<f32>>) -> Self {
        Layout::Container {
            kind: ContainerKind::Vertical,
            name: name.to_string(),
            children,
            shares,
        }
    }

    pub fn tabs(name: &str, children: Vec<Layout>) -> Self {
        Layout::Container {
            kind: ContainerKind::Tabs,
            name: name.to_string(),
            children,
            shares: None,
        }
    }

    fn name(&self) -> &str {
        match self {
            Layout::View { name, .. } | Layout::Container { name, .. } => name,
        }
    }

    /// Stable id from the node's path of names in the layout.
    fn id(&self, parent: &str) -> [u8; 16] {
        let key = format!("{parent}/{}", self.name());
        let mut bytes = [0u8; 16];
        for (i, half) in bytes.chunks_mut(8).enumerate() {
            let mut h = std::collections::hash_map::DefaultHasher::new();
            (i, &key).hash(&mut h);
            half.copy_from_slice(&h.finish().to_be_bytes());
        }
        // RFC 4122 variant and version-4 bits, so the viewer reads a well-formed UUID.
        bytes[6] = (bytes[6] & 0x0f) | 0x40;
        bytes[8] = (bytes[8] & 0x3f) | 0x80;
        bytes
    }
}

fn uuid_string(b: &[u8; 16]) -> String {
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!(
        "{}-{}-{}-{}-{}",
        &hex[0..8],
        &hex[8..12],
        &hex[12..16],
        &hex[16..20],
        &hex[20..32]
    )
}

/// A complete viewer layout.
#[derive(Debug, Clone)]
pub struct Blueprint {
    pub root: Layout,
}

impl Blueprint {
    pub fn new(root: Layout) -> Self {
        Self { root }
    }

    /// The blueprint's rows: (entity path in the blueprint store, archetype), children before parents.
    pub fn rows(&self) -> Vec<(EntityPath, Box<dyn AsComponents>)> {
        let mut rows: Vec<(EntityPath, Box<dyn AsComponents>)> = Vec::new();
        let root_id = self.root.id("");
        collect(&self.root, "", &mut rows);
        rows.push((
            EntityPath::from("viewport"),
            Box::new(
                ViewportBlueprint::new()
                    .with_root_container(RootContainer(Uuid::from(root_id)))
                    .with_auto_layout(AutoLayout(Bool(false)))
                    .with_auto_views(AutoViews(Bool(false))),
            ),
        ));
        rows
    }
}

/// Appends the rows of `node` (and its subtree); returns its blueprint path.
fn collect(
    node: &Layout,
    parent: &str,
    rows: &mut Vec<(EntityPath, Box<dyn AsComponents>)>,
) -> String {
    let id = uuid_string(&node.id(parent));
    let key = format!("{parent}/{}", node.name());
    match node {
        Layout::View {
            kind,
            name,
            origin,
            contents,
        } => {
            let path = format!("view/{id}");
            rows.push((
                EntityPath::from(format!("{path}/ViewContents")),
                Box::new(ViewContents::new(
                    contents.iter().map(|q| QueryExpression(q.clone().into())),
                )),
            ));
            rows.push((
                EntityPath::from(path.clone()),
                Box::new(
                    ViewBlueprint::new(ViewClass(kind.class().into()))
                        .with_display_name(Name(name.clone().into()))
                        .with_space_origin(origin.clone()),
                ),
            ));
            path
        }
        Layout::Container {
            kind,
            name,
            children,
            shares,
        } => {
            let child_paths: Vec<IncludedContent> = children
                .iter()
                .map(|c| IncludedContent(collect(c, &key, rows).into()))
                .collect();
            let mut arch = ContainerBlueprint::new(*kind)
                .with_display_name(Name(name.clone().into()))
                .with_contents(child_paths);
            if let Some(shares) = shares {
                arch = match kind {
                    ContainerKind::Vertical => {
                        arch.with_row_shares(shares.iter().map(|s| RowShare(Float32(*s))))
                    }
                    _ => arch.with_col_shares(shares.iter().map(|s| ColumnShare(Float32(*s)))),
                };
            }
            let path = format!("container/{id}");
            rows.push((EntityPath::from(path.clone()), Box::new(arch)));
            path
        }
    }
}
