"""The chest sensor service: reads the HuggieChest board over serial, publishes ChestSamples."""
