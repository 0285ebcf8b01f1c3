"""``palpation train``: train path models on demonstration bags and save them in one model file."""
from __future__ import annotations

HELP = "train the path models (TCN, LSTM, GRU, RNN) on demonstration bags"


def add_arguments(parser) -> None:
    parser.add_argument("--bags", required=True, help="directory of demonstration bags (or one bag)")
    parser.add_argument("--model", required=True, choices=("tcn", "lstm", "gru", "rnn", "all"),
                        help="which model to train (all: the four, in one file)")
    parser.add_argument("--out", required=True, help="model file to write (.pt)")
    parser.add_argument("--seed", type=int, help="training seed (default: config/learning.yaml)")
    parser.add_argument("--layout", choices=("joint", "per_coordinate"),
                        help="one x-y-z network or the seed's three (default: config/learning.yaml)")
    parser.add_argument("--epochs", type=int, help="epochs (default: config/learning.yaml, 15 as the seed)")
    parser.add_argument("--phantom", help="phantom of bags that do not name one (default silicone_block)")
    parser.add_argument("--params-file", help="learning params file (default: config/learning.yaml)")


def run(args) -> int:
    from palpation_ros.learning.dataset import DatasetConfig, load_demonstrations, split
    from palpation_ros.learning.models import KINDS
    from palpation_ros.learning.training import TrainingConfig, save_model_file, train

    dataset = DatasetConfig.load(args.params_file)
    config = TrainingConfig.load(args.params_file, seed=args.seed, layout=args.layout, epochs=args.epochs)
    demos = load_demonstrations(args.bags, dataset, args.phantom, progress=True)
    train_demos, test_demos = split(demos, dataset)
    kinds = list(KINDS) if args.model == "all" else [args.model]
    print(f"{len(demos)} demonstrations: {len(train_demos)} to train on, {len(test_demos)} held out "
          f"({', '.join(d.name for d in test_demos)})")
    trained = train(kinds, train_demos, test_demos, dataset, config, progress=True)
    path = save_model_file(trained, args.out)
    for kind, seconds in trained.seconds.items():
        print(f"trained {kind} ({config.layout}) in {seconds:.1f} s")
    print(f"wrote {path} (training data sha256 {trained.data_hash[:16]}…)")
    return 0
