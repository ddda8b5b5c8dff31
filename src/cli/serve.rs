//! `clothtool serve`: live demonstrations in the browser (the `serve` crate), with the
//! scene and solver of `clothtool::live`.

use std::net::IpAddr;
use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::episode::load_scene;
use clothtool::live::LiveScene;

use super::graph::RegistryArgs;
use super::simulate::FormatArg;
use super::{Context, Outcome};

/// Arguments of `clothtool serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// Built-in scene (napkin, tablecloth, drop) or a TOML scene file.
    #[arg(long, default_value = "napkin")]
    pub scene: String,
    /// Folder for the takes (`NN_<codes>_RR.xml` or `.mcap`, and `.jsonl` traces).
    #[arg(long, default_value = "demonstrations")]
    pub out: PathBuf,
    /// Port (0: any free port, printed at start).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to bind. Anything but a loopback address (127.0.0.1, ::1) is reachable
    /// from the network and needs the session token printed at start.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Recording format of the takes.
    #[arg(long, value_enum, default_value = "xml")]
    pub format: FormatArg,
    /// PEM certificate chain: serve HTTPS (WebXR off localhost needs a secure context).
    #[arg(long, requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    /// PEM private key of --tls-cert.
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Save a take in progress (marked incomplete) this often, s.
    #[arg(long, default_value_t = 5.0)]
    pub checkpoint: f64,
    /// A trained model (`clothtool.learn.export_model`): after each manipulation the page
    /// also shows the label it predicts for the cloth.
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

pub fn run(_ctx: &Context, args: ServeArgs) -> anyhow::Result<Outcome> {
    anyhow::ensure!(
        args.checkpoint.is_finite() && args.checkpoint > 0.0,
        "--checkpoint must be a positive number of seconds"
    );
    let registry = args.registry.load()?;
    let named = load_scene(&args.scene).with_context(|| format!("loading scene {}", args.scene))?;
    let mut live = LiveScene::new(named, registry.clone())
        .with_context(|| format!("building scene {}", args.scene))?;
    if let Some(path) = &args.model {
        let forest = clothtool::forest::Forest::load(path)?;
        eprintln!(
            "clothtool serve: model {} ({} trees on {}, labels {})",
            path.display(),
            forest.trees(),
            forest.repr(),
            forest.classes().join(", ")
        );
        live = live
            .with_model(forest)
            .with_context(|| format!("--model {} on scene {}", path.display(), args.scene))?;
    }
    let mut session = serve::SessionOptions::new(args.out.clone(), registry);
    session.format = match args.format {
        FormatArg::Xml => dataset::Format::Xml,
        FormatArg::Mcap => dataset::Format::Mcap,
    };
    session.scene = args.scene.clone();
    session.checkpoint_s = args.checkpoint;
    let opts = serve::ServeOptions {
        host: args.host,
        port: args.port,
        tls: args.tls_cert.clone().zip(args.tls_key.clone()),
        token: None,
    };
    if !args.host.is_loopback() {
        eprintln!(
            "warning: --host {} is reachable from the network; only a URL with the session \
             token below can connect",
            args.host
        );
        if opts.tls.is_none() {
            eprintln!(
                "warning: without --tls-cert/--tls-key a headset's browser will not offer WebXR \
                 on a LAN address (docs/serve.md: USB port forwarding or a local certificate)"
            );
        }
    }
    let server = serve::Server::start(Box::new(live), session, opts)
        .with_context(|| format!("starting the server on {}:{}", args.host, args.port))?;
    eprintln!(
        "clothtool serve: open {} (takes go to {}; Ctrl-C stops)",
        server.url("<this machine's address>"),
        args.out.display()
    );
    server.wait();
    Ok(Outcome::Success)
}
