// HuggieChest board: Arduino Mega + Adafruit BME680 (pressure) + electret mic on a MAX4466.
// Sends "ms,pressure_pa,mic*CS" lines at about 45 Hz, 115200 baud, after a header line.
// The protocol is in huggiechest_protocol.h; the host side is services/sensor/protocol.py.
#include <Wire.h>
#include <Adafruit_Sensor.h>
#include <Adafruit_BME680.h>
#include "huggiechest_protocol.h"

const uint8_t MIC_PIN = A0;
const uint32_t SAMPLE_PERIOD_MS = 22;  // 45.5 Hz

Adafruit_BME680 bme;
char line[HC_MAX_LINE];

void setup() {
  Serial.begin(115200);
  if (!bme.begin()) {
    // Without the pressure sensor there is no touch to report: say so, and keep saying it,
    // so the host logs a protocol fault instead of reading silence as "no contact".
    for (;;) {
      Serial.println("#error bme680 not found");
      delay(1000);
    }
  }
  // Fast enough for 45 Hz: forced mode, 1x pressure oversampling, temperature and humidity at
  // their minimum, no IIR filter (it would smear pats), and the gas heater off.
  bme.setTemperatureOversampling(BME680_OS_1X);
  bme.setPressureOversampling(BME680_OS_1X);
  bme.setHumidityOversampling(BME680_OS_NONE);
  bme.setIIRFilterSize(BME680_FILTER_SIZE_0);
  bme.setGasHeater(0, 0);
  Serial.println(HC_HEADER);
}

void loop() {
  uint32_t start = millis();
  bme.beginReading();  // forced mode: one conversion, read back below
  // The MAX4466 output swings around mid-rail; its peak-to-peak over the sample interval is
  // the sound level. Sample the ADC until the pressure reading is due.
  uint16_t lo = 1023, hi = 0;
  while (millis() - start < SAMPLE_PERIOD_MS - 2) {
    uint16_t v = analogRead(MIC_PIN);
    if (v < lo) lo = v;
    if (v > hi) hi = v;
  }
  if (!bme.endReading()) {
    return;  // a failed conversion sends nothing: the host sees the rate, not a fake value
  }
  uint32_t centipa = (uint32_t)(bme.pressure * 100.0f + 0.5f);
  uint16_t mic = hi >= lo ? hi - lo : 0;
  hc_format_line(line, start, centipa, mic);
  Serial.print(line);
  while (millis() - start < SAMPLE_PERIOD_MS) {
  }
}
