from firmware_emul.cli import main

raise SystemExit(main())
